"""The MPC exported as a self-contained C99 library for a real-time target (QUARC/Simulink,
a microcontroller).

- `generate`: ``export_c`` (the .c/.h, Makefile, README, timing harness and S-function,
  rendered from `templates/`).
- `data`: what is exported of the controller and its Kalman filter; `cformat`: exact
  hexadecimal-float constants; `sources`: DAQP's C sources from its PyPI sdist; `render`: the
  templates rendered, with the C both exports' harnesses and main loops share.
- `binding`: build, load through ctypes, run in ``simulate_closed_loop``.
- `nonlinear`: the NMPC (and its MHE) as C, the model by CasADi's code generator
  (``export_c`` of an NMPC); `nonlinear_binding`: that library through ctypes.
"""
