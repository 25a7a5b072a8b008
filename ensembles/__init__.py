"""tiltti.ensembles: ensemble specs, batching, xarray Datasets and NetCDF archives."""
