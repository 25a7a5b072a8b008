"""``tiltti eigen CONFIG --airspeed 50:200:25kt``: linearized whirl-flutter stability.

For each airspeed: freewheeling trim of the coupled model in axial flow (collective for zero
shaft torque on the elastic rotor; constant-speed configurations keep ``--collective`` or the
freewheeling one), linearization in multiblade coordinates, eigenanalysis. Prints the frequency,
damping ratio and decay rate of the wing beam, chord and torsion modes, writes them as NetCDF
(``--output``, default ``NAME_eigen.nc``) and plots damping against airspeed (``--plot``).

This is the cross-check of the transient perturbation method (tiltti.tiltrotor); it is a numpy
reference, about a minute per airspeed for the MTR-class model (219 DOFs) on one core.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from tiltti import __version__
from tiltti.config import ConfigError, configuration_to_dict
from tiltti.modes_command import apply_overrides, resolve_config
from tiltti.trim import KNOT, parse_airspeed_range


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser("eigen", help="linearized stability of the coupled model vs airspeed",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("config", nargs="?", default="mtr_baseline",
                        help="TOML configuration or built-in model (default mtr_baseline)")
    parser.add_argument("--airspeed", default="50:200:50kt", help="START:STOP:STEP kt or m/s")
    parser.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                        help="replace a field by dotted path (TOML value); repeatable")
    parser.add_argument("--collective", type=float, default=None,
                        help="fixed collective, deg (default: the freewheeling trim)")
    parser.add_argument("--output", type=Path, default=None, help="NetCDF file")
    parser.add_argument("--plot", type=Path, default=None, help="PNG of damping vs airspeed")
    parser.set_defaults(func=run)
    return parser


def run(args) -> int:
    from tiltti.tiltrotor import WING_MODES, eigenanalysis

    try:
        config = apply_overrides(resolve_config(args.config), args.set)
        airspeeds = parse_airspeed_range(args.airspeed) / KNOT
    except (ConfigError, ValueError) as error:
        print(f"tiltti eigen: {error}", file=sys.stderr)
        return 2
    rows = []
    print(f"{config.name}")
    print(f"{'kt':>6} {'theta0':>7} {'trim':>5}" + "".join(
        f"  {m + ' Hz':>11} {'zeta %':>7} {'1/s':>7}" for m in WING_MODES))
    guess = 30.0
    for airspeed in airspeeds:
        try:
            result = eigenanalysis(config, float(airspeed), collective_guess_deg=guess,
                                   collective_deg=args.collective)
        except (ValueError, np.linalg.LinAlgError) as error:
            print(f"{airspeed:6.1f}  failed: {error}")
            rows.append(None)
            continue
        guess = math.degrees(result.collective)
        line = f"{airspeed:6.1f} {math.degrees(result.collective):7.2f} {'ok' if result.trim_converged else 'NO':>5}"
        picked = []
        for k in range(len(WING_MODES)):
            i = result.wing_mode_index[k]
            values = ((result.frequency_hz[i], result.damping_ratio[i], result.decay_rate[i]) if i >= 0
                      else (math.nan,) * 3)
            picked.append(values)
            line += f"  {values[0]:11.3f} {100 * values[1]:7.3f} {values[2]:7.3f}"
        print(line, flush=True)
        rows.append((result, picked))
    dataset = _dataset(config, airspeeds, rows)
    output = args.output or Path(f"{Path(args.config).stem}_eigen.nc")
    dataset.to_netcdf(output)
    print(f"wrote {output}")
    if args.plot:
        _plot(dataset, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _dataset(config, airspeeds, rows):
    import xarray as xr

    from tiltti.tiltrotor import WING_MODES

    shape = (len(airspeeds), len(WING_MODES))
    values = {name: np.full(shape, np.nan) for name in ("frequency_hz", "damping_ratio", "decay_rate")}
    collective = np.full(len(airspeeds), np.nan)
    converged = np.zeros(len(airspeeds), dtype=np.int8)
    for a, row in enumerate(rows):
        if row is None:
            continue
        result, picked = row
        collective[a] = result.collective
        converged[a] = int(result.trim_converged)
        for k, (f, z, s) in enumerate(picked):
            values["frequency_hz"][a, k], values["damping_ratio"][a, k], values["decay_rate"][a, k] = f, z, s
    dims = ("airspeed", "wing_mode")
    return xr.Dataset(
        {
            "frequency_hz": (dims, values["frequency_hz"], {"units": "Hz", "long_name": "modal frequency"}),
            "damping_ratio": (dims, values["damping_ratio"], {"units": "1", "long_name": "damping ratio"}),
            "decay_rate": (dims, values["decay_rate"], {"units": "s-1", "long_name": "decay rate -Re(lambda)"}),
            "collective": ("airspeed", collective, {"units": "rad", "long_name": "trimmed collective at 0.75 R"}),
            "trim_converged": ("airspeed", converged, {"long_name": "trim converged (1) or not (0)"}),
        },
        coords={"airspeed": ("airspeed", np.asarray(airspeeds), {"units": "knot"}),
                "wing_mode": ("wing_mode", list(WING_MODES))},
        attrs={"title": f"linearized stability: {config.name}", "tiltti_version": __version__,
               "configuration": json.dumps(configuration_to_dict(config)),
               "method": "trim in axial flow, multiblade linearization (central differences), eigenanalysis"},
    )


def _plot(dataset, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for mode in dataset.wing_mode.values:
        sel = dataset.sel(wing_mode=mode)
        axes[0].plot(sel.airspeed, 100 * sel.damping_ratio, "o-", label=f"wing {mode}")
        axes[1].plot(sel.airspeed, sel.decay_rate, "o-", label=f"wing {mode}")
    axes[0].set(xlabel="airspeed (kt)", ylabel="damping ratio (% critical)")
    axes[1].set(xlabel="airspeed (kt)", ylabel="decay rate (1/s)")
    for ax in axes:
        ax.axhline(0.0, color="k", lw=0.8)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(dataset.attrs["title"])
    fig.savefig(path, dpi=150)
    plt.close(fig)
