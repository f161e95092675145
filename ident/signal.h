#pragma once
// Discrete signal operators used by identification (section 4.2.2). All are centred (no phase
// delay). Outputs at samples where a stencil does not fit are NaN, never extrapolated: callers
// exclude them explicitly and count them.

#include <span>
#include <vector>

namespace rapid::ident {

/// Eq. 4.2: ω_k = (−θ_{k−2} − 4θ_{k−1} + 4θ_{k+1} + θ_{k+2}) / 12h.
/// This is NOT the classical fourth-order stencil (θ_{k−2} − 8θ_{k−1} + 8θ_{k+1} − θ_{k+2})/12h:
/// it is the central difference of the (1/6, 2/3, 1/6)-smoothed signal, exact for polynomials up
/// to degree 2 only; its frequency response is Ω·(1 − (Ωh)²/3 + …), a smoothing differentiator.
/// NaN at the first and last two samples. `out` must have the size of `in`.
void fivePointDerivative(std::span<const double> in, double h_s, std::span<double> out);

/// The classical fourth-order central difference (θ_{k−2} − 8θ_{k−1} + 8θ_{k+1} − θ_{k+2}) / 12h:
/// exact for polynomials up to degree 4, response Ω·(1 − (Ωh)⁴/30 + …). Equivalently the
/// point value recovered from the four surrounding interval means (θ_{j+1} − θ_j)/h, which is why
/// identification uses it for point speeds. NaN at the first and last two samples.
void fourthOrderDerivative(std::span<const double> in, double h_s, std::span<double> out);

/// The smoothing half of eq. 4.2 applied twice: (1, 8, 18, 8, 1)/36. Its response
/// 1 − (Ωh)²/3 + … matches that of the five-point differentiator's implicit smoothing, so a
/// signal passed through it lines up (to second order) with a five-point derivative.
void fivePointCompanion(std::span<const double> in, std::span<double> out);

/// Normalised Gaussian window of `width` (odd) taps with standard deviation `sigma` samples.
std::vector<double> gaussianKernel(int width, double sigma);

/// Centred convolution with an odd, symmetric kernel. Outputs whose window leaves the signal or
/// contains a NaN are NaN (edges handled by exclusion, not padding). `out` may not alias `in`.
void smoothCentered(std::span<const double> in, std::span<const double> kernel,
                    std::span<double> out);

}  // namespace rapid::ident
