"""Engine runners: launch `lmp` and `yade` in a run folder (`granopack.runners` once installed)."""
