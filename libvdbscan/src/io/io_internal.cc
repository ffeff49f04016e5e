#include "io_internal.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "vdbscan/core/error.h"

namespace vdbscan::io_internal {

namespace fs = std::filesystem;

namespace {
const char* const kPhoto[] = {".png", ".jpg", ".jpeg", ".ppm", ".pgm", ".pnm"};
const char* const kMaskExtra[] = {".pbm", ".bmp", ".tif", ".tiff"};
const char* const kSlice[] = {".png", ".tif", ".tiff"};
}  // namespace

std::string lowercase(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string lowerExtension(const std::string& path) { return lowercase(fs::path(path).extension().string()); }

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

bool isImageExtension(const std::string& extension, ImageKind kind) {
  const std::string e = lowercase(extension);
  if (kind == ImageKind::Slice) return std::find(std::begin(kSlice), std::end(kSlice), e) != std::end(kSlice);
  for (const char* k : kPhoto)
    if (e == k) return true;
  if (kind == ImageKind::Mask)
    for (const char* k : kMaskExtra)
      if (e == k) return true;
  return false;
}

std::string imageExtensionList(ImageKind kind) {
  std::vector<std::string> all(std::begin(kPhoto), std::end(kPhoto));
  if (kind == ImageKind::Slice) all.assign(std::begin(kSlice), std::end(kSlice));
  if (kind == ImageKind::Mask) all.insert(all.end(), std::begin(kMaskExtra), std::end(kMaskExtra));
  std::string out;
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (i) out += i + 1 == all.size() ? " or " : ", ";
    out += all[i].substr(1);
  }
  return out;
}

std::vector<fs::path> listFiles(const std::string& folder) {
  std::vector<fs::path> files;
  std::error_code ec;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->is_regular_file(ec)) files.push_back(it->path());
  }
  if (ec) throw IoError(folder + ": cannot list folder: " + ec.message());
  std::sort(files.begin(), files.end(),
            [](const fs::path& a, const fs::path& b) { return a.filename() < b.filename(); });
  return files;
}

std::vector<TextLine> tokenizeLines(const std::string& text, bool hash_comments) {
  std::vector<TextLine> lines;
  std::istringstream in(text);
  std::string raw;
  int number = 0;
  while (std::getline(in, raw)) {
    ++number;
    if (hash_comments) {
      const auto hash = raw.find('#');
      if (hash != std::string::npos) raw.erase(hash);
    }
    std::istringstream words(raw);
    TextLine line;
    line.number = number;
    std::string w;
    while (words >> w) line.tokens.push_back(w);
    if (!line.tokens.empty()) lines.push_back(std::move(line));
  }
  return lines;
}

bool parseFiniteDouble(const std::string& token, double* value) {
  if (token.empty() || std::isspace(static_cast<unsigned char>(token[0]))) return false;
  const char* begin = token.c_str();
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(begin, &end);
  if (end == begin || *end != '\0' || errno == ERANGE || !std::isfinite(v)) return false;
  *value = v;
  return true;
}

bool parseInteger(const std::string& token, long long lo, long long hi, long long* value) {
  if (token.empty() || std::isspace(static_cast<unsigned char>(token[0]))) return false;
  const char* begin = token.c_str();
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(begin, &end, 10);
  if (end == begin || *end != '\0' || errno == ERANGE || v < lo || v > hi) return false;
  *value = v;
  return true;
}

}  // namespace vdbscan::io_internal
