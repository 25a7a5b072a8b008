"""``tiltti run SPEC.toml -o OUT.nc``: run an ensemble spec and write its archive.

The spec's ``model`` names a batch runner in :data:`RUNNER_FACTORIES` (model name -> runner
factory, or ``"module:attribute"`` of one, imported when used). The coupled tiltrotor model
registers itself there; ``--runner MODULE:ATTRIBUTE`` names any other factory. Without a spec the
built-in default spec ``tiltti/ensembles/specs/default.toml`` runs. ``--workers N`` (a local
cluster) or ``--scheduler ADDRESS`` runs the batches on Dask (``pip install "tiltti[dask]"``).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Mapping
from pathlib import Path

from tiltti.ensembles.run import EnsembleResult, RunnerFactory, run_ensemble
from tiltti.ensembles.spec import load_spec

#: Model name (the spec's ``model``) -> batch runner factory, or "module:attribute" of one.
RUNNER_FACTORIES: dict[str, RunnerFactory | str] = {
    "tiltrotor": "tiltti.ensembles.tiltrotor_runner:TiltrotorRunner",
}
DEFAULT_SPEC = Path(__file__).resolve().parent / "specs" / "default.toml"


class CommandError(ValueError):
    """A command-line request that cannot be carried out; the message says why."""


def import_factory(reference: str) -> RunnerFactory:
    """The object named by ``"module:attribute"``."""
    module_name, _, attribute = reference.partition(":")
    if not module_name or not attribute:
        raise CommandError(f"runner {reference!r}: expected MODULE:ATTRIBUTE")
    try:
        return getattr(importlib.import_module(module_name), attribute)
    except (ImportError, AttributeError) as exc:
        raise CommandError(f"runner {reference!r} cannot be imported: {exc}") from exc


def runner_factory(model: str,
                   registry: Mapping[str, RunnerFactory | str] = RUNNER_FACTORIES) -> RunnerFactory:
    """The runner factory registered for ``model``; an unknown name lists the registered ones."""
    if model not in registry:
        known = ", ".join(sorted(registry)) or "none yet"
        raise CommandError(f"no batch runner for model {model!r}; registered models: {known}")
    factory = registry[model]
    return import_factory(factory) if isinstance(factory, str) else factory


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``run`` to the ``tiltti`` subcommands."""
    parser = subparsers.add_parser(
        "run", help="run an ensemble spec and write its NetCDF archive",
        description=__doc__.split("\n\n")[0])
    parser.add_argument("spec", nargs="?", type=Path,
                        help="ensemble spec (TOML); default: the built-in default spec")
    parser.add_argument("-o", "--output", type=Path,
                        help="archive to write (default: SPEC name with .nc, here)")
    parser.add_argument("--batch-size", type=int, help="cases per batch (default: the spec's)")
    parser.add_argument("--batch-dir", type=Path,
                        help="folder of the batch files (default: OUTPUT.batches)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="run on a local Dask cluster of N workers")
    where.add_argument("--scheduler", help="run on the Dask scheduler at ADDRESS")
    parser.add_argument("--runner", help="batch runner factory MODULE:ATTRIBUTE "
                                         "(default: the one registered for the spec's model)")
    parser.add_argument("--remove-batches", action="store_true",
                        help="delete the batch files once the archive is written (no resume)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run_command)
    return parser


def summary(result: EnsembleResult) -> str:
    """One line about a finished run."""
    counts = ", ".join(f"{count} {status}" for status, count in result.status_counts)
    resumed = f", {len(result.batches_skipped)} resumed" if result.batches_skipped else ""
    return (f"{result.cases} cases ({counts}); {len(result.batches_run)} batches run{resumed}; "
            f"archive {result.output}; {result.elapsed_s:.1f} s")


def _execute(args: argparse.Namespace) -> EnsembleResult:
    spec_path = args.spec or DEFAULT_SPEC
    if not spec_path.is_file():
        raise CommandError(f"{spec_path}: no such spec"
                           + ("" if args.spec else " (no built-in default spec is installed)"))
    spec = load_spec(spec_path)
    factory = import_factory(args.runner) if args.runner else runner_factory(spec.model)
    output = args.output or Path(spec_path.stem + ".nc")
    action = f"tiltti run {spec_path} -o {output}"
    options = dict(batch_size=args.batch_size, batch_dir=args.batch_dir,
                   progress=not args.no_progress, action=action,
                   remove_batches=args.remove_batches)
    if args.workers is None and args.scheduler is None:
        return run_ensemble(spec, factory(), output, **options)
    try:
        from tiltti.ensembles.distributed import DaskExecutor, dask_client
    except ImportError as exc:
        raise CommandError(f"--workers/--scheduler need Dask: pip install 'tiltti[dask]' ({exc})")
    with dask_client(scheduler=args.scheduler, workers=args.workers) as client:
        return run_ensemble(spec, factory(), output, executor=DaskExecutor(client, factory),
                            **options)


def run_command(args: argparse.Namespace) -> int:
    """``tiltti run``: 0 when the archive is written, 2 for a bad spec or request.

    When the archive carries damping (``damping_ratio`` over case and channel, as the tiltrotor
    runner writes), its stability figures and flutter-speed table follow (``tiltti map``).
    """
    try:
        result = _execute(args)
    except (ValueError, OSError) as exc:
        print(f"tiltti run: error: {exc}", file=sys.stderr)
        return 2
    print(summary(result))
    return stability_figures(Path(result.output))


def stability_figures(archive_path: Path) -> int:
    """``tiltti map`` on a finished archive that holds damping; 0 when there is none to map."""
    import xarray as xr

    from tiltti.ensembles import map_command

    with xr.open_dataset(archive_path) as root:
        if "damping_ratio" not in root.variables:
            return 0
    return map_command.run(argparse.Namespace(
        input=archive_path, group=None, where=[], skip_unreliable=True, airspeed=None,
        parameter=None, mode=None, variable="damping_ratio", output=archive_path.parent))
