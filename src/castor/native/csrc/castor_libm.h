/* The model's non-exact maths functions, castor's own (castor_libm.c): the same bits on every
 * platform, and no dependency on a recent glibc (docs/tooling.md). A file that includes this
 * header after <math.h> calls them for sin, cos, tan, atan, tanh, pow and hypot; the functions it
 * still takes from the C library (sqrt, fabs, floor, ceil, fmin, fmax, nextafter, scalbn) are
 * exact by IEEE 754 and C99, so they give the same bits everywhere too. */
#ifndef CASTOR_LIBM_H
#define CASTOR_LIBM_H
#include <math.h>

double castor_sin(double x);
double castor_cos(double x);
double castor_tan(double x);
double castor_atan(double x);
double castor_tanh(double x);
double castor_pow(double x, double y);
double castor_hypot(double x, double y);

#ifndef CASTOR_LIBM_IMPLEMENTATION
#undef sin
#undef cos
#undef tan
#undef atan
#undef tanh
#undef pow
#undef hypot
#define sin(x) castor_sin(x)
#define cos(x) castor_cos(x)
#define tan(x) castor_tan(x)
#define atan(x) castor_atan(x)
#define tanh(x) castor_tanh(x)
#define pow(x, y) castor_pow(x, y)
#define hypot(x, y) castor_hypot(x, y)
#endif
#endif
