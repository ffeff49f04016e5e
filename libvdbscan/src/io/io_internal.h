// Private helpers of the io module, shared by every reader and writer (one copy each):
// file-name extensions, the image extensions the data-set folder and stacks accept, listing a
// folder, a line tokenizer with '#' comments and strict number parsing, and little-endian bytes.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <type_traits>
#include <vector>

namespace vdbscan::io_internal {

/// ASCII lower case.
std::string lowercase(std::string s);
/// The extension of `path` in lower case, with its dot (".png"); "" when there is none.
std::string lowerExtension(const std::string& path);
/// True when `s` ends with `suffix` (case-sensitive).
bool endsWith(const std::string& s, const std::string& suffix);

/// Which images a folder may hold.
enum class ImageKind {
  Photo,  ///< .png .jpg .jpeg .ppm .pgm .pnm
  Mask,   ///< the photo extensions and .pbm .bmp .tif .tiff
  Slice   ///< CT slices, 8/16-bit greyscale kept at full depth: .png .tif .tiff
};
/// Whether `extension` (with its dot, any case) is an image file of that kind.
bool isImageExtension(const std::string& extension, ImageKind kind);
/// "png, jpg, jpeg, ppm, pgm or pnm": the extensions for messages.
std::string imageExtensionList(ImageKind kind);

/// InputError when decoding the image at `path` would need more than the memory budget, from
/// the size its header declares (PNG, JPEG, Netpbm; other formats are left to OpenCV's own
/// pixel limit). Cheap: reads the header only.
void checkImageBudget(const std::string& path);

/// Regular files directly in `folder`, sorted by file name; IoError naming the folder when it
/// cannot be listed.
std::vector<std::filesystem::path> listFiles(const std::string& folder);

/// One non-blank line of a text file, split on white space.
struct TextLine {
  int number = 0;  ///< 1-based line number in the file
  std::vector<std::string> tokens;
};
/// The non-blank lines of `text`, '\r' removed, with everything from a '#' to the end of the
/// line cut when `hash_comments`.
std::vector<TextLine> tokenizeLines(const std::string& text, bool hash_comments = true);

/// Parses the whole of `token` as a finite double (no trailing characters, no overflow).
bool parseFiniteDouble(const std::string& token, double* value);
/// Parses the whole of `token` as a decimal integer in [lo, hi].
bool parseInteger(const std::string& token, long long lo, long long hi, long long* value);

/// Appends the bytes of `value` to `out` in little-endian order, whatever the host's (binary
/// PLY and STL bodies).
template <typename T>
void appendLittleEndian(std::string& out, T value) {
  static_assert(std::is_arithmetic_v<T>, "a number");
  unsigned char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  const std::uint16_t probe = 1;
  unsigned char low = 0;
  std::memcpy(&low, &probe, 1);
  if (low == 0) std::reverse(bytes, bytes + sizeof(T));  // big-endian host
  out.append(reinterpret_cast<const char*>(bytes), sizeof(T));
}

}  // namespace vdbscan::io_internal
