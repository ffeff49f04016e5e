// DICOM series reader (GDCM). Two passes: headers first (no pixel data) to sort and check the
// series, then one slice at a time through the sink, so at most one slice is held densely.
#include <gdcmAttribute.h>
#include <gdcmDataSet.h>
#include <gdcmImage.h>
#include <gdcmImageReader.h>
#include <gdcmReader.h>
#include <gdcmTrace.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <vector>

#include "io_internal.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/memory.h"
#include "volume_internal.h"

namespace fs = std::filesystem;

namespace vdbscan::io_internal {
namespace {

struct SliceHeader {
  std::string file;
  int rows = 0, cols = 0;
  openvdb::Vec3d position{0.0}, row_dir{1, 0, 0}, col_dir{0, 1, 0};
  double pixel_spacing_row = 1.0;  // between rows (along the column direction), mm
  double pixel_spacing_col = 1.0;  // between columns (along the row direction), mm
  double slope = 1.0, intercept = 0.0;
  double thickness = 0.0;
  int bits_allocated = 0, pixel_representation = 0;
  bool has_padding = false;
  double padding = 0.0;  // stored value, before rescaling
  double along_normal = 0.0;
};

/// True when the file carries the DICOM Part 10 preamble ("DICM" at byte 128), or starts
/// like a preamble-less data set (implicit little-endian, first tag in group 0008 or 0002,
/// as old CT files are).
bool hasDicmMagic(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  unsigned char b[132] = {};
  in.read(reinterpret_cast<char*>(b), 132);
  if (in.gcount() == 132 && std::memcmp(b + 128, "DICM", 4) == 0) return true;
  return in.gcount() >= 8 && (b[0] == 0x08 || b[0] == 0x02) && b[1] == 0x00 && b[3] == 0x00;
}

/// The element structure of a DICOM file, walked before GDCM sees it. Debian's GDCM keeps its
/// assertions, and a file truncated inside an element header aborts the process inside
/// gdcm::Reader ("Should not happen"); so every element (the File Meta Information, the data
/// set, nested sequences and items, encapsulated pixel data) must lie inside the file, or the
/// file is refused. The data set is walked in the byte order of its transfer syntax (explicit
/// big endian too); a file whose transfer syntax the walk cannot follow (deflated, missing,
/// not a DICOM UID) is refused before GDCM guesses at it: a 641-byte file with a well-formed
/// meta group and such a syntax made GDCM ask for more than 2 GB (found by libFuzzer).
class DicomWalk {
 public:
  /// Truncated: an element runs past the end, or the bytes are not an element (corrupt).
  enum class Result { End, Delimiter, Truncated, Unknown };

  explicit DicomWalk(std::vector<unsigned char> bytes) : b_(std::move(bytes)) {}

  /// The data set (not the File Meta Information, always little endian) is big endian.
  void setBigEndian(bool big) { big_ = big; }

  /// Elements from `p` to the end (or to a delimiter when `nested`).
  Result walk(std::size_t& p, bool explicit_vr, bool meta_only, int depth) const {
    if (depth > 32) return Result::Unknown;
    const std::size_t end = b_.size();
    while (p < end) {
      if (end - p < 8) return Result::Truncated;
      // Group 0002 is little endian in every transfer syntax; the tag decides the byte order.
      const bool meta = le16(p) == 0x0002;
      const auto u16 = [&](std::size_t q) { return big_ && !meta ? be16(q) : le16(q); };
      const auto u32 = [&](std::size_t q) { return big_ && !meta ? be32(q) : le32(q); };
      const unsigned group = u16(p), element = u16(p + 2);
      if (meta_only && !meta) return Result::End;
      std::uint64_t length = 0;
      if (group == 0xfffe) {  // item and delimiters: tag + 4-byte length, no VR
        length = u32(p + 4);
        p += 8;
        if (element == 0xe00d || element == 0xe0dd) return Result::Delimiter;
        if (element != 0xe000) return Result::Truncated;  // not an item: corrupt
      } else if (explicit_vr || group == 0x0002) {
        const char v0 = char(b_[p + 4]), v1 = char(b_[p + 5]);
        // The VRs of PS3.5 6.2; anything else is not an element (GDCM asserts on it).
        static const char* const vrs[] = {"AE", "AS", "AT", "CS", "DA", "DS", "DT", "FL", "FD",
                                          "IS", "LO", "LT", "OB", "OD", "OF", "OL", "OV", "OW",
                                          "PN", "SH", "SL", "SQ", "SS", "ST", "SV", "TM", "UC",
                                          "UI", "UL", "UN", "UR", "US", "UT", "UV"};
        static const char* const long_vrs[] = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                               "SV", "UC", "UN", "UR", "UT", "UV"};
        bool known = false, long_form = false;
        for (const char* vr : vrs) known = known || (vr[0] == v0 && vr[1] == v1);
        for (const char* vr : long_vrs) long_form = long_form || (vr[0] == v0 && vr[1] == v1);
        if (!known) return Result::Truncated;  // not a VR: corrupt
        if (long_form) {
          if (end - p < 12) return Result::Truncated;
          length = u32(p + 8);
          p += 12;
        } else {
          length = u16(p + 6);
          p += 8;
        }
      } else {
        length = u32(p + 4);
        p += 8;
      }
      if (length == 0xffffffffu) {  // undefined length: items up to a delimiter
        const Result r = walk(p, explicit_vr, false, depth + 1);
        if (r != Result::Delimiter) return r == Result::End ? Result::Truncated : r;
        continue;
      }
      if (length > end - p) return Result::Truncated;
      p += std::size_t(length);
    }
    return Result::End;
  }

  unsigned le16(std::size_t p) const { return unsigned(b_[p]) | (unsigned(b_[p + 1]) << 8); }
  std::uint32_t le32(std::size_t p) const {
    return std::uint32_t(le16(p)) | (std::uint32_t(le16(p + 2)) << 16);
  }
  unsigned be16(std::size_t p) const { return (unsigned(b_[p]) << 8) | unsigned(b_[p + 1]); }
  std::uint32_t be32(std::size_t p) const {
    return (std::uint32_t(be16(p)) << 16) | std::uint32_t(be16(p + 2));
  }
  const std::vector<unsigned char>& bytes() const { return b_; }

 private:
  std::vector<unsigned char> b_;
  bool big_ = false;
};

/// InputError when the element structure of `file` (a DICOM file by its magic) is truncated.
void checkDicomStructure(const std::string& file) {
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(file, ec);
  if (ec) return;  // GDCM reports the unreadable file
  checkAllocation(size, file + ": the DICOM file");
  std::vector<unsigned char> bytes(size);
  std::ifstream in(file, std::ios::binary);
  in.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(size));
  if (std::uintmax_t(in.gcount()) != size) return;
  DicomWalk w(std::move(bytes));
  const auto& b = w.bytes();
  const std::string bad =
      file + ": DICOM file truncated or corrupt (an element runs past the end of the file)";
  std::size_t p = 0;
  bool explicit_vr = false;
  if (b.size() >= 132 && std::memcmp(b.data() + 128, "DICM", 4) == 0) {
    p = 132;
    const std::size_t meta_start = p;
    if (w.walk(p, true, true, 0) == DicomWalk::Result::Truncated) throw InputError(bad);
    // A Part 10 file holds its File Meta Information (group 0002) right after the prefix;
    // without it GDCM guesses, and a 549-byte file made it allocate 2 GB (found by libFuzzer).
    if (p == meta_start)
      throw InputError(file +
                       ": DICOM file corrupt: no File Meta Information (group 0002) after the 'DICM' prefix");
    // The meta group's declared length (0002,0000) must end inside the file too, and a data
    // set must follow it (GDCM reads past the end otherwise).
    if (b.size() >= meta_start + 12 && w.le16(meta_start) == 0x0002 && w.le16(meta_start + 2) == 0x0000 &&
        w.le16(meta_start + 6) == 4) {
      const std::uint64_t meta_end = meta_start + 12 + std::uint64_t(w.le32(meta_start + 8));
      if (meta_end >= b.size()) throw InputError(bad);
    }
    if (p >= b.size()) throw InputError(bad);
    // The transfer syntax (0002,0010) among the meta elements just walked.
    std::string syntax;
    for (std::size_t q = meta_start; q + 8 <= p;) {
      const unsigned len = w.le16(q + 6);
      if (w.le16(q) == 0x0002 && w.le16(q + 2) == 0x0010 && q + 8 + len <= p) {
        syntax.assign(reinterpret_cast<const char*>(b.data() + q + 8), len);
        while (!syntax.empty() && (syntax.back() == '\0' || syntax.back() == ' ')) syntax.pop_back();
        break;
      }
      const std::string vr(reinterpret_cast<const char*>(b.data() + q + 4), 2);
      const bool long_form = vr == "OB" || vr == "OW" || vr == "UN" || vr == "SQ" || vr == "UT";
      q += long_form ? 12 + std::size_t(w.le32(q + 8)) : 8 + std::size_t(len);
    }
    // The syntaxes of PS3.5 10 and Annex A: implicit little endian; explicit big endian
    // (retired); deflated (refused: the walk would have to inflate it); every other one,
    // encapsulated (JPEG, RLE, JPEG 2000, ...) included, explicit little endian.
    if (syntax.empty())
      throw InputError(
          file + ": DICOM file corrupt: no Transfer Syntax UID (0002,0010) in the File Meta Information");
    if (syntax.find_first_not_of("0123456789.") != std::string::npos || syntax.size() > 64)
      throw InputError(
          file + ": DICOM file corrupt: the Transfer Syntax UID (0002,0010) is not a UID (digits and dots)");
    if (syntax == "1.2.840.10008.1.2.1.99")
      throw InputError(
          file +
          ": deflated DICOM (transfer syntax 1.2.840.10008.1.2.1.99) is not supported; convert it "
          "first, e.g. `gdcmconv --raw IN OUT`");
    if (syntax.rfind("1.2.840.10008.1.2", 0) != 0)
      throw InputError(file + ": DICOM transfer syntax '" + syntax +
                       "' is not a DICOM transfer syntax (1.2.840.10008.1.2...)");
    explicit_vr = syntax != "1.2.840.10008.1.2";
    w.setBigEndian(syntax == "1.2.840.10008.1.2.2");
  } else {
    explicit_vr = b.size() >= 6 && b[4] >= 'A' && b[4] <= 'Z' && b[5] >= 'A' && b[5] <= 'Z';
  }
  if (w.walk(p, explicit_vr, false, 0) == DicomWalk::Result::Truncated) throw InputError(bad);
}

template <std::uint16_t G, std::uint16_t E>
bool has(const gdcm::DataSet& ds) {
  return ds.FindDataElement(gdcm::Tag(G, E)) && !ds.GetDataElement(gdcm::Tag(G, E)).IsEmpty();
}

/// InputError when element (G,E) of `ds` is present with a VR its attribute cannot take:
/// GDCM's Attribute::SetFromDataSet asserts on that (found by libFuzzer: Rows as a string).
template <std::uint16_t G, std::uint16_t E>
void checkVr(const gdcm::DataSet& ds, const std::string& file) {
  if (!ds.FindDataElement(gdcm::Tag(G, E))) return;
  const gdcm::VR vr = ds.GetDataElement(gdcm::Tag(G, E)).GetVR();
  gdcm::Attribute<G, E> a{};
  if (a.GetVR().Compatible(vr) || vr == gdcm::VR::INVALID) return;
  std::ostringstream os;
  os << file << ": DICOM element " << gdcm::Tag(G, E) << " has VR " << vr << ", not " << a.GetVR();
  throw InputError(os.str());
}

/// Reads the header of `file`; false when it is not a DICOM image at all (skipped).
bool readHeader(const std::string& file, SliceHeader* h) {
  // A file that neither carries the Part 10 prefix nor starts like a data set is not DICOM,
  // and GDCM is never asked: on a few stray bytes (4 bytes `02 00 00 da`, found by libFuzzer)
  // its meta-information reader aborts the process ("Should not happen").
  if (!hasDicmMagic(file)) return false;
  checkDicomStructure(file);
  gdcm::Reader reader;
  reader.SetFileName(file.c_str());
  const std::set<gdcm::Tag> skip;
  if (!reader.ReadUpToTag(gdcm::Tag(0x7fe0, 0x0010), skip)) {
    if (hasDicmMagic(file))
      throw InputError(file + ": DICOM file that cannot be parsed (truncated or corrupt?)");
    return false;
  }
  const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
  // Every attribute read below.
  checkVr<0x0028, 0x0010>(ds, file);
  checkVr<0x0028, 0x0011>(ds, file);
  checkVr<0x0020, 0x0032>(ds, file);
  checkVr<0x0020, 0x0037>(ds, file);
  checkVr<0x0028, 0x0030>(ds, file);
  checkVr<0x0028, 0x1053>(ds, file);
  checkVr<0x0028, 0x1052>(ds, file);
  checkVr<0x0018, 0x0050>(ds, file);
  checkVr<0x0028, 0x0100>(ds, file);
  checkVr<0x0028, 0x0002>(ds, file);
  checkVr<0x0028, 0x0101>(ds, file);
  checkVr<0x0028, 0x0102>(ds, file);
  checkVr<0x0028, 0x0103>(ds, file);
  if (!has<0x0028, 0x0010>(ds) || !has<0x0028, 0x0011>(ds)) {
    if (hasDicmMagic(file)) throw InputError(file + ": DICOM file without an image (no Rows / Columns)");
    return false;
  }
  // The retired Recognition Code (0008,0010): GDCM's image reader asserts that it names
  // ACR-NEMA when present (gdcmPixmapReader.cxx:633, found by libFuzzer), so anything else is
  // refused here.
  if (ds.FindDataElement(gdcm::Tag(0x0008, 0x0010))) {
    const gdcm::ByteValue* bv = ds.GetDataElement(gdcm::Tag(0x0008, 0x0010)).GetByteValue();
    const std::string code = bv ? std::string(bv->GetPointer(), bv->GetLength()) : std::string();
    if (!code.empty() && code.rfind("ACR-NEMA", 0) != 0 && code.rfind("ACRNEMA", 0) != 0 &&
        code.rfind("MIPS 2.0", 0) != 0)
      throw InputError(file + ": DICOM Recognition Code (0008,0010) is not ACR-NEMA");
  }
  h->file = file;
  gdcm::Attribute<0x0028, 0x0010> rows;
  rows.SetFromDataSet(ds);
  gdcm::Attribute<0x0028, 0x0011> cols;
  cols.SetFromDataSet(ds);
  h->rows = rows.GetValue();
  h->cols = cols.GetValue();
  if (h->rows <= 0 || h->cols <= 0) {
    throw InputError(file + ": DICOM image of " + std::to_string(h->cols) + "x" + std::to_string(h->rows) +
                     " pixels (Rows / Columns must be at least 1)");
  }
  if (!has<0x0020, 0x0032>(ds))
    throw InputError(file +
                     ": DICOM slice without ImagePositionPatient (0020,0032): cannot place it in the series");
  gdcm::Attribute<0x0020, 0x0032> ipp;
  ipp.SetFromDataSet(ds);
  h->position = openvdb::Vec3d(ipp.GetValue(0), ipp.GetValue(1), ipp.GetValue(2));
  if (has<0x0020, 0x0037>(ds)) {
    gdcm::Attribute<0x0020, 0x0037> iop;
    iop.SetFromDataSet(ds);
    h->row_dir = openvdb::Vec3d(iop.GetValue(0), iop.GetValue(1), iop.GetValue(2));
    h->col_dir = openvdb::Vec3d(iop.GetValue(3), iop.GetValue(4), iop.GetValue(5));
    if (h->row_dir.length() < 0.5 || h->col_dir.length() < 0.5)
      throw InputError(file + ": ImageOrientationPatient (0020,0037) is degenerate");
    h->row_dir.normalize();
    h->col_dir.normalize();
  }
  if (has<0x0028, 0x0030>(ds)) {
    gdcm::Attribute<0x0028, 0x0030> ps;
    ps.SetFromDataSet(ds);
    h->pixel_spacing_row = ps.GetValue(0);
    h->pixel_spacing_col = ps.GetValue(1);
    if (!(h->pixel_spacing_row > 0) || !(h->pixel_spacing_col > 0))
      throw InputError(file + ": PixelSpacing (0028,0030) must be positive");
  }
  if (has<0x0028, 0x1053>(ds)) {
    gdcm::Attribute<0x0028, 0x1053> slope;
    slope.SetFromDataSet(ds);
    h->slope = slope.GetValue();
  }
  if (has<0x0028, 0x1052>(ds)) {
    gdcm::Attribute<0x0028, 0x1052> intercept;
    intercept.SetFromDataSet(ds);
    h->intercept = intercept.GetValue();
  }
  if (has<0x0018, 0x0050>(ds)) {
    gdcm::Attribute<0x0018, 0x0050> thick;
    thick.SetFromDataSet(ds);
    h->thickness = thick.GetValue();
  }
  gdcm::Attribute<0x0028, 0x0100> bits;
  if (has<0x0028, 0x0100>(ds)) {
    bits.SetFromDataSet(ds);
    h->bits_allocated = bits.GetValue();
  }
  // GDCM's PixelFormat asserts (process abort) on values outside these; CT slices are one
  // sample of 8 to 64 bits.
  if (has<0x0028, 0x0002>(ds)) {
    gdcm::Attribute<0x0028, 0x0002> spp;
    spp.SetFromDataSet(ds);
    if (spp.GetValue() != 1)
      throw InputError(file + ": SamplesPerPixel (0028,0002) is " + std::to_string(spp.GetValue()) +
                       "; CT slices have 1");
  }
  if (h->bits_allocated != 0 && h->bits_allocated != 8 && h->bits_allocated != 16 &&
      h->bits_allocated != 32 && h->bits_allocated != 64)
    throw InputError(file + ": BitsAllocated (0028,0100) is " + std::to_string(h->bits_allocated) +
                     " (8, 16, 32 or 64)");
  if (has<0x0028, 0x0101>(ds)) {
    gdcm::Attribute<0x0028, 0x0101> stored;
    stored.SetFromDataSet(ds);
    if (stored.GetValue() == 0 || (h->bits_allocated && stored.GetValue() > h->bits_allocated))
      throw InputError(file + ": BitsStored (0028,0101) is " + std::to_string(stored.GetValue()));
  }
  if (has<0x0028, 0x0102>(ds)) {
    gdcm::Attribute<0x0028, 0x0102> high;
    high.SetFromDataSet(ds);
    if (h->bits_allocated && high.GetValue() >= h->bits_allocated)
      throw InputError(file + ": HighBit (0028,0102) is " + std::to_string(high.GetValue()));
  }
  if (has<0x0028, 0x0103>(ds)) {
    gdcm::Attribute<0x0028, 0x0103> rep;
    rep.SetFromDataSet(ds);
    h->pixel_representation = rep.GetValue();
  }
  // PixelPaddingValue is US or SS by PixelRepresentation: read its two bytes directly
  // (little-endian transfer syntaxes, by far the most common for CT).
  if (has<0x0028, 0x0120>(ds)) {
    const gdcm::ByteValue* bv = ds.GetDataElement(gdcm::Tag(0x0028, 0x0120)).GetByteValue();
    if (bv && bv->GetLength() >= 2) {
      const auto* p = reinterpret_cast<const unsigned char*>(bv->GetPointer());
      const std::uint16_t u = std::uint16_t(p[0] | (p[1] << 8));
      h->padding = h->pixel_representation == 1 ? double(std::int16_t(u)) : double(u);
      h->has_padding = true;
    }
  }
  return true;
}

std::string vecText(const openvdb::Vec3d& v) {
  std::ostringstream os;
  os << "(" << v[0] << ", " << v[1] << ", " << v[2] << ")";
  return os.str();
}

/// A DICOM series, one slice decoded per readSlice().
class DicomSlices final : public VolumeSliceReader {
 public:
  DicomSlices(const std::string& folder, const VolumeReadOptions& options);
  void readSlice(int k, float* out) override;

 private:
  std::vector<SliceHeader> slices_;
  SliceHeader ref_;
  std::size_t n_ = 0;
  std::vector<char> buffer_;
  int next_ = 0;
};

}  // namespace

DicomSlices::DicomSlices(const std::string& folder, const VolumeReadOptions& options) {
  if (!fs::is_directory(folder))
    throw IoError(folder + ": not a folder (a DICOM series is read from its folder)");
  // The library never prints: GDCM's own warnings would go to stderr; our errors say it all.
  gdcm::Trace::WarningOff();
  gdcm::Trace::ErrorOff();
  gdcm::Trace::DebugOff();

  std::vector<SliceHeader> slices;
  std::size_t skipped = 0;
  for (const fs::path& file : listFiles(folder)) {
    const std::string f = file.string();
    SliceHeader h;
    if (readHeader(f, &h)) {
      slices.push_back(h);
    } else {
      ++skipped;
    }
  }
  if (slices.empty()) throw InputError(folder + ": no DICOM image in this folder");

  // Consistency: one size, one orientation, one sample format.
  const SliceHeader& ref = slices.front();
  for (const auto& s : slices) {
    if (s.rows != ref.rows || s.cols != ref.cols) {
      std::ostringstream os;
      os << s.file << ": slice of " << s.cols << "x" << s.rows << " pixels in a series of " << ref.cols << "x"
         << ref.rows << " (" << ref.file << ")";
      throw InputError(os.str());
    }
    if ((s.row_dir - ref.row_dir).length() > 1e-4 || (s.col_dir - ref.col_dir).length() > 1e-4) {
      throw InputError(s.file + ": orientation " + vecText(s.row_dir) + " " + vecText(s.col_dir) +
                       " differs from " + vecText(ref.row_dir) + " " + vecText(ref.col_dir) + " of " +
                       ref.file);
    }
    if (std::abs(s.pixel_spacing_row - ref.pixel_spacing_row) > 1e-6 * ref.pixel_spacing_row ||
        std::abs(s.pixel_spacing_col - ref.pixel_spacing_col) > 1e-6 * ref.pixel_spacing_col) {
      throw InputError(s.file + ": pixel spacing differs from that of " + ref.file);
    }
    if (s.bits_allocated != ref.bits_allocated || s.pixel_representation != ref.pixel_representation) {
      throw InputError(
          s.file + ": sample format (BitsAllocated / PixelRepresentation) differs from that of " + ref.file);
    }
  }
  const openvdb::Vec3d normal = ref.row_dir.cross(ref.col_dir).unit();
  for (auto& s : slices) s.along_normal = s.position.dot(normal);
  std::stable_sort(slices.begin(), slices.end(), [](const SliceHeader& a, const SliceHeader& b) {
    return a.along_normal < b.along_normal;
  });

  const double in_plane = std::min(ref.pixel_spacing_row, ref.pixel_spacing_col);
  double step = ref.thickness > 0 ? ref.thickness : in_plane;
  if (slices.size() > 1) {
    for (std::size_t i = 1; i < slices.size(); ++i) {
      if (slices[i].along_normal - slices[i - 1].along_normal < 1e-3 * in_plane) {
        std::ostringstream os;
        os << slices[i].file << ": duplicate slice position " << slices[i].along_normal
           << " along the slice normal, also held by " << slices[i - 1].file;
        throw InputError(os.str());
      }
    }
    step = (slices.back().along_normal - slices.front().along_normal) / double(slices.size() - 1);
    for (std::size_t i = 1; i < slices.size(); ++i) {
      const double d = slices[i].along_normal - slices[i - 1].along_normal;
      if (std::abs(d - step) > 0.01 * step) {
        std::ostringstream os;
        os << slices[i].file << ": uneven slice spacing: " << d << " from " << slices[i - 1].file
           << " where the series averages " << step << " (a missing slice?)";
        throw InputError(os.str());
      }
    }
  }

  double background = 0.0;
  if (options.background) {
    background = *options.background;
  } else {
    bool same_padding = ref.has_padding;
    for (const auto& s : slices) {
      same_padding = same_padding && s.has_padding &&
                     s.padding * s.slope + s.intercept == ref.padding * ref.slope + ref.intercept;
    }
    if (same_padding) {
      background = ref.padding * ref.slope + ref.intercept;
    } else {
      const SampleType t =
          ref.bits_allocated <= 8    ? (ref.pixel_representation ? SampleType::Int8 : SampleType::UInt8)
          : ref.bits_allocated <= 16 ? (ref.pixel_representation ? SampleType::Int16 : SampleType::UInt16)
                                     : (ref.pixel_representation ? SampleType::Int32 : SampleType::UInt32);
      // The type's floor mapped through the rescale: the lowest value a slice can hold.
      double lo = std::numeric_limits<double>::infinity();
      for (const auto& s : slices) lo = std::min(lo, typeFloor(t) * s.slope + s.intercept);
      background = std::isfinite(lo) ? lo : typeFloor(t);
    }
  }

  const openvdb::Coord dims(ref.cols, ref.rows, int(slices.size()));
  const std::size_t n = std::size_t(ref.cols) * std::size_t(ref.rows);
  // Rows x Columns come from the header (up to 65535 each, 17 GB as float): the dense slice
  // buffers are checked against the budget here, and the pixel data against the header below,
  // before anything of that size is allocated.
  const std::size_t stored_bytes = std::max(1, ref.bits_allocated / 8);
  checkAllocation(std::uint64_t(n) * (sizeof(float) + stored_bytes),
                  ref.file + ": one " + std::to_string(ref.cols) + "x" + std::to_string(ref.rows) + " slice",
                  "check Rows / Columns; if they are right, raise --max-memory");
  // Column index i steps along the row direction by the spacing between columns, and row index
  // j along the column direction by the spacing between rows (DICOM PS3.3 C.7.6.2.1.1).
  axes_ = {ref.row_dir * ref.pixel_spacing_col, ref.col_dir * ref.pixel_spacing_row, normal * step};
  origin_ = slices.front().position;
  info_.format = "dicom";
  info_.dims = dims;
  info_.spacing = openvdb::Vec3d(ref.pixel_spacing_col, ref.pixel_spacing_row, step);
  info_.origin = origin_;
  info_.files = slices.size();
  info_.skipped_files = skipped;
  info_.background = background;
  info_.rescale_slope = ref.slope;
  info_.rescale_intercept = ref.intercept;
  n_ = n;
  ref_ = ref;
  slices_ = std::move(slices);
}

void DicomSlices::readSlice(int k, float* out) {
  if (k < next_ || k >= info_.dims.z())
    throw Error("DICOM reader: slice " + std::to_string(k) + " out of order");
  const SliceHeader& ref = ref_;
  const std::size_t n = n_;
  std::vector<char>& buffer = buffer_;
  {
    const SliceHeader& s = slices_[std::size_t(k)];
    gdcm::ImageReader reader;
    reader.SetFileName(s.file.c_str());
    if (!reader.Read())
      throw InputError(s.file + ": DICOM pixel data cannot be read (truncated or corrupt file?)");
    const gdcm::Image& image = reader.GetImage();
    const gdcm::PixelFormat pf = image.GetPixelFormat();
    if (pf.GetSamplesPerPixel() != 1)
      throw InputError(s.file + ": " + std::to_string(pf.GetSamplesPerPixel()) +
                       " samples per pixel; CT slices have 1");
    if (image.GetDimension(0) != unsigned(ref.cols) || image.GetDimension(1) != unsigned(ref.rows)) {
      throw InputError(s.file + ": pixel data size differs from its Rows / Columns");
    }
    SampleType type;
    switch (pf.GetScalarType()) {
      case gdcm::PixelFormat::INT8:
        type = SampleType::Int8;
        break;
      case gdcm::PixelFormat::UINT8:
        type = SampleType::UInt8;
        break;
      case gdcm::PixelFormat::INT12:
      case gdcm::PixelFormat::INT16:
        type = SampleType::Int16;
        break;
      case gdcm::PixelFormat::UINT12:
      case gdcm::PixelFormat::UINT16:
        type = SampleType::UInt16;
        break;
      case gdcm::PixelFormat::INT32:
        type = SampleType::Int32;
        break;
      case gdcm::PixelFormat::UINT32:
        type = SampleType::UInt32;
        break;
      case gdcm::PixelFormat::FLOAT32:
        type = SampleType::Float32;
        break;
      case gdcm::PixelFormat::FLOAT64:
        type = SampleType::Float64;
        break;
      default:
        throw InputError(s.file + ": unsupported DICOM pixel format");
    }
    const std::size_t want = n * sampleBytes(type);
    // GetBufferLength() is computed from the header; for uncompressed data what the file holds
    // is the pixel element's own length.
    const gdcm::ByteValue* raw = image.GetDataElement().GetByteValue();
    const unsigned long have =
        raw ? std::min<unsigned long>(raw->GetLength(), image.GetBufferLength()) : image.GetBufferLength();
    if (have < want)
      throw InputError(s.file + ": pixel data holds " + std::to_string(have) + " bytes, " +
                       std::to_string(want) + " needed (truncated?)");
    checkAllocation(std::uint64_t(image.GetBufferLength()) + n * sizeof(float), s.file + ": pixel data");
    buffer.resize(image.GetBufferLength());
    if (!image.GetBuffer(buffer.data()))
      throw InputError(s.file + ": DICOM pixel data cannot be decoded (truncated or corrupt file?)");
    // GDCM hands out the samples in the host's byte order.
    const std::uint16_t one = 1;
    unsigned char little = 0;
    std::memcpy(&little, &one, 1);
    decodeSamples(reinterpret_cast<const unsigned char*>(buffer.data()), n, type,
                  little ? ByteOrder::Little : ByteOrder::Big, s.slope, s.intercept, out);
    // The type GDCM decodes (known once the first slice is read).
    info_.sample_type = toString(type);
    bytes_read_ += want;
  }
  next_ = k + 1;
}

std::unique_ptr<VolumeSliceReader> openDicomSlices(const std::string& folder,
                                                   const VolumeReadOptions& options) {
  return std::make_unique<DicomSlices>(folder, options);
}

openvdb::FloatGrid::Ptr readDicomSeries(const std::string& folder, const VolumeReadOptions& options,
                                        VolumeSummary* summary, Progress* progress) {
  DicomSlices reader(folder, options);
  return readAllSlices(reader, options.grid_name, summary, progress);
}

}  // namespace vdbscan::io_internal
