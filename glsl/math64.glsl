// math64.glsl: log and exp in double precision, which GLSL does not have, for the f64
// lighting's pow (powers.glsl with LIGHT_REAL 64).

#ifndef MATH64_GLSL
#define MATH64_GLSL

// GLSL has no double pow, exp or log: these are accurate to a few f64 ulps on the range the
// lighting model uses (x in (0, 1], e >= 0, so e log x <= 0).
const double LN2_HI = 6.93147180369123816490e-01lf;   // ln 2 split so k LN2_HI is exact
const double LN2_LO = 1.90821492927058770002e-10lf;

// log x = k ln 2 + log m, m in [sqrt(1/2), sqrt 2); log m = 2 atanh(s), s = (m-1)/(m+1),
// |s| <= 0.1716, by its series to s^23 (the next term is below 1e-18 relative).
double log_d(double x) {
    int k;
    double m = frexp(x, k);
    if (m < 0.70710678118654752lf) {
        m *= 2.0lf;
        k -= 1;
    }
    double s = (m - 1.0lf) / (m + 1.0lf);
    double s2 = s * s;
    double t = 1.0lf / 23.0lf;
    for (int j = 21; j >= 1; j -= 2) t = t * s2 + 1.0lf / double(j);
    return 2.0lf * s * t + double(k) * LN2_HI + double(k) * LN2_LO;
}

// exp y = 2^k e^r, |r| <= ln2 / 2, e^r by its Taylor series to r^17.
double exp_d(double y) {
    if (y < -745.0lf) return 0.0lf;
    if (y > 709.0lf) return 1.7976931348623157e308lf;
    double k = floor(y / (LN2_HI + LN2_LO) + 0.5lf);
    double r = (y - k * LN2_HI) - k * LN2_LO;
    double t = 1.0lf;
    for (int j = 17; j >= 1; --j) t = 1.0lf + t * r / double(j);
    return ldexp(t, int(k));
}

#endif
