#include "thermal_models/basis.h"

namespace thermocal::models {

std::vector<double> ChebyshevToMonomial(const std::vector<double>& chebyshev,
                                        const TemperatureScale& scale, double ref_c) {
  if (!scale.IsValid()) throw std::invalid_argument("ChebyshevToMonomial: empty temperature range");
  const int n = static_cast<int>(chebyshev.size());
  if (n == 0) return {};
  // Polynomials in x as monomial coefficient vectors, via the recurrence.
  std::vector<std::vector<double>> tk(n, std::vector<double>(n, 0.0));
  tk[0][0] = 1.0;
  if (n > 1) tk[1][1] = 1.0;
  for (int k = 2; k < n; ++k) {
    for (int j = 0; j < n; ++j) {
      double v = -tk[k - 2][j];
      if (j > 0) v += 2.0 * tk[k - 1][j - 1];
      tk[k][j] = v;
    }
  }
  std::vector<double> in_x(n, 0.0);
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j) in_x[j] += chebyshev[k] * tk[k][j];
  // x = a + b (T - ref) with b = 1/half_span, a = (ref - mid)/half_span. Expand (a + b u)^j.
  const double b = 1.0 / scale.half_span_c();
  const double a = (ref_c - scale.mid_c()) * b;
  std::vector<double> out(n, 0.0);
  std::vector<double> power(n, 0.0);  // coefficients in u of (a + b u)^j
  power[0] = 1.0;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i <= j; ++i) out[i] += in_x[j] * power[i];
    // power <- power * (a + b u)
    for (int i = j + 1; i >= 1; --i)
      if (i < n) power[i] = power[i] * a + power[i - 1] * b;
    power[0] *= a;
  }
  return out;
}

}  // namespace thermocal::models
