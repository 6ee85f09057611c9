// Joint angles <-> encoder pulses, and the RC1G reader that derives pulses/degree from the
// controller's parameter file (pulses per axis revolution = 4096 * RC1G(980+i) / RC1G(972+i)).
#include <cmath>
#include <map>
#include <regex>
#include <sstream>

#include "hp6glue/error.hpp"
#include "hp6glue/kinematics.hpp"

namespace hp6glue {

namespace {
void check_config(const PulseConfig& c, std::size_t dof) {
  if (c.pulses_per_deg.size() != dof || c.zero_pulse.size() != dof)
    throw InvalidArgument("pulse config: need " + std::to_string(dof) + " ratios and zero offsets");
  for (double r : c.pulses_per_deg)
    if (!std::isfinite(r) || r == 0) throw InvalidArgument("pulse config: ratios must be finite and non-zero");
}
}  // namespace

void joints_to_pulses(const PulseConfig& c, const double* q, std::size_t n, std::size_t dof, std::int64_t* out) {
  check_config(c, dof);
  for (std::size_t k = 0; k < n * dof; ++k) {
    const std::size_t i = k % dof;
    if (!std::isfinite(q[k])) throw InvalidArgument("q[" + std::to_string(k / dof) + "]: not finite");
    out[k] = static_cast<std::int64_t>(std::llround(c.zero_pulse[i] + c.pulses_per_deg[i] * q[k] * 180.0 / M_PI));
  }
}

void pulses_to_joints(const PulseConfig& c, const std::int64_t* p, std::size_t n, std::size_t dof, double* out) {
  check_config(c, dof);
  for (std::size_t k = 0; k < n * dof; ++k) {
    const std::size_t i = k % dof;
    out[k] = (static_cast<double>(p[k]) - c.zero_pulse[i]) / c.pulses_per_deg[i] * M_PI / 180.0;
  }
}

PulseConfig pulse_config_from_rc1g(const std::string& text, std::size_t axes, const std::string& source) {
  std::map<long, long> values;
  std::istringstream in(text);
  std::string line;
  bool in_section = false;
  long next = 0;
  int lineno = 0;
  const std::regex indexed(R"(^\s*RC1G\s*\(?\s*(\d+)\s*\)?\s*=\s*(-?\d+)\s*$)", std::regex::icase);
  const std::regex section(R"(^\s*//\s*([A-Za-z0-9]+)\s*$)");
  std::smatch mt;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (std::regex_match(line, mt, indexed)) {
      values[std::stol(mt[1])] = std::stol(mt[2]);
      continue;
    }
    if (std::regex_match(line, mt, section)) {
      std::string name = mt[1];
      for (auto& ch : name) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
      in_section = name == "RC1G";
      next = 0;
      continue;
    }
    if (line.rfind("///", 0) == 0 || line.rfind("//", 0) == 0) {
      in_section = false;
      continue;
    }
    if (!in_section) continue;
    std::stringstream ss(line);
    std::string tok;
    while (std::getline(ss, tok, ',')) {
      const auto b = tok.find_first_not_of(" \t"), e = tok.find_last_not_of(" \t");
      if (b == std::string::npos) continue;
      const std::string t = tok.substr(b, e - b + 1);
      try {
        std::size_t used = 0;
        const long v = std::stol(t, &used);
        if (used != t.size()) throw std::invalid_argument(t);
        values[next++] = v;
      } catch (const std::exception&) {
        throw InputError(source + ":" + std::to_string(lineno) + ": RC1G value '" + t + "' is not an integer");
      }
    }
  }
  PulseConfig c;
  for (std::size_t i = 0; i < axes; ++i) {
    const long num_i = 980 + static_cast<long>(i), den_i = 972 + static_cast<long>(i);
    for (long idx : {num_i, den_i})
      if (!values.count(idx)) throw InputError(source + ": RC1G(" + std::to_string(idx) + ") not found");
    if (values[den_i] == 0) throw InputError(source + ": RC1G(" + std::to_string(den_i) + ") is 0");
    c.pulses_per_deg.push_back(4096.0 * static_cast<double>(values[num_i]) / static_cast<double>(values[den_i]) /
                               360.0);
    c.zero_pulse.push_back(0.0);
  }
  return c;
}

}  // namespace hp6glue
