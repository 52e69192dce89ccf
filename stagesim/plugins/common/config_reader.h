// Copyright 2025 stagesim authors. Apache-2.0.
//
// Plumbing shared by the stagesim MuJoCo plugins (stagesim.irc, stagesim.piezo, stagesim.flexure): reading
// typed config attributes with units, reporting the first error as "<plugin> instance '<name>': config
// '<key>' = '<value>' [<unit>] <what>" through mju_warning (MuJoCo's compile error itself only says
// "plugin->init failed"), the MuJoCo version check, and the plugin registration. Header-only; every plugin library is one
// translation unit built with hidden visibility, so each library has its own copy of `last_error`.

#ifndef STAGESIM_PLUGINS_COMMON_CONFIG_READER_H_
#define STAGESIM_PLUGINS_COMMON_CONFIG_READER_H_

#include <mujoco/mujoco.h>

#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace stagesim::plugin {

// The last configuration error of this thread, readable through the library's
// stagesim_<plugin>_last_error() C function.
inline thread_local char last_error[512] = "";

// Formats the message into `last_error` and passes it to mju_warning.
inline void Warn(const char* format, ...) {
  va_list args;
  va_start(args, format);
  std::vsnprintf(last_error, sizeof(last_error), format, args);
  va_end(args);
  mju_warning("%s", last_error);
}

// Decodes padded base64 (RFC 4648, standard alphabet) of little-endian IEEE-754 doubles into `out`;
// false if a character is not of the alphabet, the padding is wrong or the bytes are not whole doubles.
inline bool DecodeDoubles(const char* text, std::vector<double>* out) {
  auto sextet = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  size_t n = std::strlen(text);
  while (n && (text[n - 1] == ' ' || text[n - 1] == '\t' || text[n - 1] == '\n')) --n;  // trailing blanks
  if (n % 4) return false;
  std::vector<unsigned char> bytes;
  bytes.reserve(n / 4 * 3);
  for (size_t i = 0; i < n; i += 4) {
    int v[4];
    int pad = 0;
    for (int k = 0; k < 4; ++k) {
      const char c = text[i + k];
      if (c == '=' && i + 4 == n && k >= 2) {
        v[k] = 0;
        ++pad;
      } else if (pad) {
        return false;  // data after padding
      } else if ((v[k] = sextet(c)) < 0) {
        return false;
      }
    }
    const unsigned triple = (v[0] << 18) | (v[1] << 12) | (v[2] << 6) | v[3];
    bytes.push_back(static_cast<unsigned char>(triple >> 16));
    if (pad < 2) bytes.push_back(static_cast<unsigned char>(triple >> 8));
    if (pad < 1) bytes.push_back(static_cast<unsigned char>(triple));
  }
  if (bytes.size() % 8) return false;
  out->resize(bytes.size() / 8);
  for (size_t j = 0; j < out->size(); ++j) {
    std::uint64_t bits = 0;
    for (int k = 7; k >= 0; --k) bits = (bits << 8) | bytes[8 * j + k];  // little-endian
    std::memcpy(&(*out)[j], &bits, sizeof(double));
  }
  return true;
}

class ConfigReader {
 public:
  ConfigReader(const mjModel* m, int instance, const char* plugin_name)
      : m_(m), instance_(instance), plugin_name_(plugin_name), name_(InstanceName()) {}

  bool ok() const { return ok_; }

  // Reads a finite real number [unit]; `fallback` if the key is absent.
  double Real(const char* key, double fallback, const char* unit) {
    const char* s = mj_getPluginConfig(m_, instance_, key);
    if (!s || !*s) return fallback;
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(s, &end);
    while (end && (*end == ' ' || *end == '\t')) ++end;
    if (end == s || (end && *end) || !std::isfinite(v)) {
      Fail(key, s, unit, "must be a finite number");
      return fallback;
    }
    return v;
  }

  // Reads an integer in [lo, hi]; `fallback` if the key is absent.
  long long Integer(const char* key, long long fallback, long long lo, long long hi,
                    const char* unit) {
    const char* s = mj_getPluginConfig(m_, instance_, key);
    if (!s || !*s) return fallback;
    char* end = nullptr;
    errno = 0;
    const long long v = std::strtoll(s, &end, 10);
    while (end && (*end == ' ' || *end == '\t')) ++end;
    if (end == s || (end && *end) || errno == ERANGE || v < lo || v > hi) {
      char what[96];
      std::snprintf(what, sizeof(what), "must be an integer in [%lld, %lld]", lo, hi);
      Fail(key, s, unit, what);
      return fallback;
    }
    return v;
  }

  // A whitespace-separated list of at most `max_entries` finite numbers (empty if the key is absent),
  // or "b64:" and the base64 (RFC 4648, padded) of the numbers as little-endian IEEE-754 doubles: exact,
  // and written and read in microseconds where the shortest decimals of a condensed mechanism's 2211
  // numbers take milliseconds.
  std::vector<double> List(const char* key, const char* unit, int max_entries) {
    std::vector<double> out;
    const char* s = mj_getPluginConfig(m_, instance_, key);
    if (!s) return out;
    const char* t = s;
    while (*t == ' ' || *t == '\t' || *t == '\n') ++t;
    if (std::strncmp(t, "b64:", 4) == 0) {
      if (!DecodeDoubles(t + 4, &out)) {
        Fail(key, "b64:...", unit, "must be 'b64:' and the base64 of little-endian doubles (8 bytes each)");
        out.clear();
        return out;
      }
      for (double v : out) {
        if (!std::isfinite(v)) {
          Fail(key, "b64:...", unit, "must be a list of finite numbers");
          out.clear();
          return out;
        }
      }
      if (!WithinEntries(key, "b64:...", unit, out.size(), max_entries)) out.clear();
      return out;
    }
    const char* p = s;
    while (true) {
      while (*p == ' ' || *p == '\t' || *p == '\n') ++p;
      if (!*p) break;
      char* end = nullptr;
      const double v = std::strtod(p, &end);
      if (end == p || !std::isfinite(v) ||
          (*end && *end != ' ' && *end != '\t' && *end != '\n')) {
        Fail(key, s, unit, "must be a list of finite numbers separated by spaces");
        out.clear();
        return out;
      }
      out.push_back(v);
      if (!WithinEntries(key, "...", unit, out.size(), max_entries)) {
        out.clear();
        return out;
      }
      p = end;
    }
    return out;
  }

  // False (after reporting it) if a list of `size` entries has more than `max_entries`.
  bool WithinEntries(const char* key, const char* shown, const char* unit, size_t size, int max_entries) {
    if (static_cast<int>(size) <= max_entries) return true;
    char what[96];
    std::snprintf(what, sizeof(what), "has more than %d entries", max_entries);
    Fail(key, shown, unit, what);
    return false;
  }

  std::string String(const char* key) {
    const char* s = mj_getPluginConfig(m_, instance_, key);
    return s ? std::string(s) : std::string();
  }

  // Reports `key = value [unit] <what>` once (the first error) through mju_warning.
  void Fail(const char* key, const char* value, const char* unit, const char* what) {
    if (!ok_) return;
    ok_ = false;
    Warn("%s instance '%s': config '%s' = '%s' [%s] %s", plugin_name_, name_.c_str(), key, value,
         unit, what);
  }

  void FailNumber(const char* key, double value, const char* unit, const char* what) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.17g", value);
    Fail(key, buf, unit, what);
  }

  // False (after a warning naming both versions) if the running MuJoCo is not the one built against:
  // the plugin ABI changes with every release.
  bool VersionMatches() {
    if (mj_version() == mjVERSION_HEADER) return true;
    ok_ = false;
    Warn("%s instance '%s': built against MuJoCo %d but running in MuJoCo %d (%s); "
         "rebuild stagesim (pip install -e .)", plugin_name_, name_.c_str(), mjVERSION_HEADER,
         mj_version(), mj_versionString());
    return false;
  }

  const std::string& name() const { return name_; }

 private:
  std::string InstanceName() const {
    const char* n = mj_id2name(m_, mjOBJ_PLUGIN, instance_);
    if (n && *n) return n;
    char buf[32];
    std::snprintf(buf, sizeof(buf), "#%d", instance_);
    return buf;
  }

  const mjModel* m_;
  int instance_;
  const char* plugin_name_;
  std::string name_;
  bool ok_ = true;
};

// Registers a plugin with MuJoCo (the registration every stagesim plugin makes); `capability` is
// mjPLUGIN_ACTUATOR or mjPLUGIN_PASSIVE.
inline void RegisterPlugin(const char* name, int capability, const char* const* attributes,
                           int nattribute, decltype(mjpPlugin::nstate) nstate,
                           decltype(mjpPlugin::init) init, decltype(mjpPlugin::destroy) destroy,
                           decltype(mjpPlugin::reset) reset, decltype(mjpPlugin::compute) compute,
                           decltype(mjpPlugin::advance) advance) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = name;
  plugin.capabilityflags |= capability;
  plugin.nattribute = nattribute;
  plugin.attributes = attributes;
  plugin.nstate = nstate;
  plugin.init = init;
  plugin.destroy = destroy;
  plugin.reset = reset;
  plugin.compute = compute;
  plugin.advance = advance;
  mjp_registerPlugin(&plugin);
}

// Registers an actuator plugin (stagesim.irc, stagesim.piezo).
inline void RegisterActuatorPlugin(const char* name, const char* const* attributes, int nattribute,
                                   decltype(mjpPlugin::nstate) nstate, decltype(mjpPlugin::init) init,
                                   decltype(mjpPlugin::destroy) destroy, decltype(mjpPlugin::reset) reset,
                                   decltype(mjpPlugin::compute) compute,
                                   decltype(mjpPlugin::advance) advance) {
  RegisterPlugin(name, mjPLUGIN_ACTUATOR, attributes, nattribute, nstate, init, destroy, reset,
                 compute, advance);
}

}  // namespace stagesim::plugin

#endif  // STAGESIM_PLUGINS_COMMON_CONFIG_READER_H_
