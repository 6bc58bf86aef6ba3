"""A stand-in of Simulink's ``simstruc.h`` (not Simulink's: the few macros the exported
S-functions use, over a plain struct), for the tests that compile and drive the exported
S-function wrappers without MATLAB."""

SIMSTRUC = r"""
#include <stddef.h>
typedef double real_T;
typedef int int_T;
typedef struct { int_T nparams, nin, nout, in_w[4], out_w[2], dwork_w, dwork_type, nsample;
                 double ts, offset; const char *error; const real_T *in[4]; real_T *out[2]; void *dwork; } SimStruct;
#define SS_DOUBLE 0
#define SS_OPTION_EXCEPTION_FREE_CODE 1
#define UNUSED_ARG(x) (void)(x)
#define ssSetNumSFcnParams(S, n) ((S)->nparams = (n))
#define ssGetNumSFcnParams(S) ((S)->nparams)
#define ssGetSFcnParamsCount(S) 0
#define ssSetNumContStates(S, n) (void)(n)
#define ssSetNumDiscStates(S, n) (void)(n)
#define ssSetNumInputPorts(S, n) ((S)->nin = (n), 1)
#define ssSetInputPortWidth(S, i, w) ((S)->in_w[i] = (w))
#define ssSetInputPortDirectFeedThrough(S, i, f) (void)(f)
#define ssSetInputPortRequiredContiguous(S, i, f) (void)(f)
#define ssSetNumOutputPorts(S, n) ((S)->nout = (n), 1)
#define ssSetOutputPortWidth(S, i, w) ((S)->out_w[i] = (w))
#define ssSetNumSampleTimes(S, n) ((S)->nsample = (n))
#define ssSetNumRWork(S, n) (void)(n)
#define ssSetNumIWork(S, n) (void)(n)
#define ssSetNumPWork(S, n) (void)(n)
#define ssSetNumModes(S, n) (void)(n)
#define ssSetNumNonsampledZCs(S, n) (void)(n)
#define ssSetNumDWork(S, n) (void)(n)
#define ssSetDWorkWidth(S, i, w) ((S)->dwork_w = (w))
#define ssSetDWorkDataType(S, i, t) ((S)->dwork_type = (t))
#define ssSetOptions(S, o) (void)(o)
#define ssSetSampleTime(S, i, t) ((S)->ts = (t))
#define ssSetOffsetTime(S, i, t) ((S)->offset = (t))
#define ssSetErrorStatus(S, msg) ((S)->error = (msg))
#define ssGetDWork(S, i) ((S)->dwork)
#define ssGetInputPortRealSignal(S, i) ((S)->in[i])
#define ssGetOutputPortRealSignal(S, i) ((S)->out[i])
"""
