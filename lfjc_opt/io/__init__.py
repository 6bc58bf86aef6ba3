"""Files in and out.

- `log`: the `Log` type (one experiment's samples in SI units) and its CSV form.
- `operations`: detrend, filter, decimate, resample, merge (`Logs`, several experiments), plot.
- `matlog`: MATLAB ``.mat`` logs in the layouts lab software writes.
- `readers`: one entry point for a log file of any supported format.
- `files`: safe output files (atomic writes, never over an input, checked before the work).
"""
