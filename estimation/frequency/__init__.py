"""Measured frequency response, against the model's.

- `sine`: gain and phase of sine runs at their excitation frequency.
- `inputs`: what an estimate asks of a log: outputs present, an exciting input, no aliasing.
- `welch`: broadband runs (chirp, PRBS) by Welch-averaged cross-spectra.
- `measure`: a mixed set of logs, each by the method that fits it, joined per output.
- `compare`: measured points against models: figures of merit.
- `bode`: the Bode figure of measured points over the models' curves.
- `fit`: parameters fitted to measured points, alone or jointly with a time-domain fit.
- `refine`: a time-domain fit refined by measured points (a lab set's sine runs), all its estimates updated.
- `options`: the estimate's methods and the parameters a fit may free (what the command line's help shows).
"""
