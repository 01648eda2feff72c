"""HTTP service over the region engine: validates, calls the engine, maps errors to HTTP."""
