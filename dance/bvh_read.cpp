// The BVH reader of dance/bvh_read.h: a line-numbered tokenizer, an iterative (not recursive:
// a hostile file may nest deeply) hierarchy parser, and a frame reader that checks every line.
#include "dance/bvh_read.h"

#include <charconv>
#include <cmath>
#include <cstring>
#include <set>
#include <zlib.h>

#include "common/atomic_file.h"
#include "common/error.h"

namespace m2d {
namespace {

constexpr size_t kMaxInflatedBytes = size_t(1) << 30;  // 1 GiB: CMU's longest take is ~10 MB
constexpr int kMaxJoints = 1024;
constexpr double kMaxValue = 1e9;  // degrees or units: beyond this a float loses every digit

[[noreturn]] void fail(const std::string& name, int line, const std::string& what) {
  throw Error(Status::bad_file, name + ":" + std::to_string(line) + ": " + what);
}

struct Token {
  std::string text;
  int line;
};

// Splits [begin, end) of one line into whitespace-separated words.
void split_words(const char* begin, const char* end, std::vector<std::pair<const char*, const char*>>& out) {
  out.clear();
  const char* p = begin;
  while (p < end) {
    while (p < end && (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\f' || *p == '\v')) ++p;
    const char* q = p;
    while (q < end && !(*q == ' ' || *q == '\t' || *q == '\r' || *q == '\f' || *q == '\v')) ++q;
    if (q > p) out.emplace_back(p, q);
    p = q;
  }
}

bool parse_float(const char* b, const char* e, double* v) {
  if (b < e && *b == '+') ++b;
  const auto r = std::from_chars(b, e, *v);
  return r.ec == std::errc() && r.ptr == e;
}

double number(const std::string& name, const Token& t, const char* what) {
  double v = 0;
  if (!parse_float(t.text.data(), t.text.data() + t.text.size(), &v))
    fail(name, t.line, std::string(what) + ": '" + t.text + "' is not a number");
  if (!std::isfinite(v)) fail(name, t.line, std::string(what) + ": " + t.text + " is not finite");
  if (std::fabs(v) > kMaxValue) fail(name, t.line, std::string(what) + ": " + t.text + " is out of range (|v| <= 1e9)");
  return v;
}

// Channel codes: 0..2 position x y z, 3..5 rotation x y z.
int channel_code(const std::string& s) {
  static const char* names[] = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"};
  for (int i = 0; i < 6; ++i)
    if (s == names[i]) return i;
  return -1;
}

struct JointSpec {
  std::string name;
  int parent = -1;
  bool end_site = false;
  bool has_offset = false, has_channels = false;
  int line = 0;
  double offset[3] = {0, 0, 0};
  std::vector<int> channels;
};

std::string inflate_gzip(const std::string& name, const std::string& in) {
  z_stream zs;
  std::memset(&zs, 0, sizeof zs);
  if (inflateInit2(&zs, 16 + MAX_WBITS) != Z_OK) throw Error(Status::internal, name + ": zlib inflateInit2 failed");
  std::string out;
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
  zs.avail_in = static_cast<uInt>(in.size());
  char buf[1 << 16];
  int rc = Z_OK;
  while (rc != Z_STREAM_END) {
    zs.next_out = reinterpret_cast<Bytef*>(buf);
    zs.avail_out = sizeof buf;
    rc = inflate(&zs, Z_NO_FLUSH);
    if (rc != Z_OK && rc != Z_STREAM_END) {
      const std::string msg = zs.msg ? zs.msg : "error " + std::to_string(rc);
      inflateEnd(&zs);
      throw Error(Status::bad_file, name + ": corrupt gzip data (" + msg + ")");
    }
    out.append(buf, sizeof buf - zs.avail_out);
    if (out.size() > kMaxInflatedBytes) {
      inflateEnd(&zs);
      throw Error(Status::bad_file, name + ": inflates to more than 1 GiB; not a motion file");
    }
    if (rc == Z_OK && zs.avail_in == 0 && zs.avail_out != 0) {
      inflateEnd(&zs);
      throw Error(Status::bad_file, name + ": gzip data ends early (truncated file)");
    }
  }
  inflateEnd(&zs);
  return out;
}

}  // namespace

Quat quat_from_euler(const int* axes, const float* degrees, int count) {
  Quat q = {0, 0, 0, 1};
  for (int i = 0; i < count; ++i) {
    Vec3 axis = {0, 0, 0};
    axis[axes[i]] = 1;
    q = quat_multiply(q, quat_from_axis_angle(axis, degrees[i] * static_cast<float>(M_PI / 180.0)));
  }
  return q;
}

BvhClip parse_bvh(const std::string& text, const std::string& name, const BvhReadOptions& opt) {
  if (!(opt.scale > 0) || !std::isfinite(opt.scale))
    throw Error(Status::bad_argument, name + ": BVH scale must be a positive number of metres per unit");
  // Hierarchy tokens up to the MOTION line.
  std::vector<Token> toks;
  std::vector<std::pair<const char*, const char*>> words;
  const char* p = text.data();
  const char* end = p + text.size();
  int line = 0, motion_line = 0;
  const char* motion_at = nullptr;
  while (p < end) {
    const char* nl = static_cast<const char*>(std::memchr(p, '\n', static_cast<size_t>(end - p)));
    const char* le = nl ? nl : end;
    ++line;
    split_words(p, le, words);
    p = nl ? nl + 1 : end;
    if (!words.empty() && std::string(words[0].first, words[0].second) == "MOTION") {
      if (words.size() > 1) fail(name, line, "MOTION must stand alone on its line");
      motion_line = line;
      motion_at = p;
      break;
    }
    for (auto& w : words) toks.push_back({std::string(w.first, w.second), line});
  }

  std::vector<JointSpec> joints;
  std::vector<int> stack;  // open blocks (joint indices)
  size_t i = 0;
  auto next = [&](const char* what) -> const Token& {
    if (i >= toks.size()) fail(name, toks.empty() ? 1 : toks.back().line, std::string("file ends inside the hierarchy, expected ") + what);
    return toks[i++];
  };
  if (toks.empty() || toks[0].text != "HIERARCHY") fail(name, toks.empty() ? 1 : toks[0].line, "a BVH file starts with HIERARCHY");
  ++i;
  bool root_done = false;
  while (i < toks.size()) {
    const Token& t = toks[i++];
    if (t.text == "ROOT" || t.text == "JOINT" || t.text == "End") {
      if (t.text == "ROOT" && (root_done || !stack.empty()))
        fail(name, t.line, root_done ? "a second ROOT: m2d reads one skeleton per file" : "ROOT inside another joint");
      if (t.text != "ROOT" && stack.empty()) fail(name, t.line, t.text + " outside the ROOT block");
      if (!stack.empty() && joints[stack.back()].end_site) fail(name, t.line, "an End Site has no children");
      if (joints.size() >= static_cast<size_t>(kMaxJoints)) fail(name, t.line, "more than 1024 joints");
      JointSpec j;
      j.line = t.line;
      j.parent = stack.empty() ? -1 : stack.back();
      if (t.text == "End") {
        const Token& s = next("'Site'");
        if (s.text != "Site") fail(name, s.line, "expected 'End Site', found 'End " + s.text + "'");
        j.end_site = true;
        j.name = joints[j.parent].name + "_end";
      } else {
        const Token& n = next("a joint name");
        if (n.text == "{" || n.text == "}") fail(name, n.line, t.text + " without a name");
        j.name = n.text;
      }
      const Token& b = next("'{'");
      if (b.text != "{") fail(name, b.line, "expected '{' after " + t.text + " " + j.name + ", found '" + b.text + "'");
      joints.push_back(std::move(j));
      stack.push_back(static_cast<int>(joints.size()) - 1);
    } else if (t.text == "OFFSET") {
      if (stack.empty()) fail(name, t.line, "OFFSET outside a joint");
      JointSpec& j = joints[stack.back()];
      if (j.has_offset) fail(name, t.line, "joint '" + j.name + "' has a second OFFSET");
      for (double& v : j.offset) v = number(name, next("three OFFSET values"), "OFFSET");
      j.has_offset = true;
    } else if (t.text == "CHANNELS") {
      if (stack.empty()) fail(name, t.line, "CHANNELS outside a joint");
      JointSpec& j = joints[stack.back()];
      if (j.end_site) fail(name, t.line, "an End Site has no CHANNELS");
      if (j.has_channels) fail(name, t.line, "joint '" + j.name + "' has a second CHANNELS");
      const Token& c = next("a channel count");
      const double n = number(name, c, "CHANNELS count");
      if (n != std::floor(n) || n < 0 || n > 6) fail(name, c.line, "CHANNELS count " + c.text + " is not an integer in [0, 6]");
      std::set<int> seen;
      for (int k = 0; k < static_cast<int>(n); ++k) {
        const Token& ch = next("a channel name");
        const int code = channel_code(ch.text);
        if (code < 0)
          fail(name, ch.line, "unknown channel '" + ch.text + "' (expected X/Y/Z followed by position or rotation)");
        if (!seen.insert(code).second) fail(name, ch.line, "channel '" + ch.text + "' appears twice on joint '" + j.name + "'");
        if (code < 3 && j.parent >= 0)
          throw Error(Status::unsupported, name + ":" + std::to_string(ch.line) + ": joint '" + j.name +
                                               "' has a position channel; m2d reads translation on the ROOT only");
        j.channels.push_back(code);
      }
      j.has_channels = true;
    } else if (t.text == "}") {
      if (stack.empty()) fail(name, t.line, "unbalanced '}': no block is open");
      const JointSpec& j = joints[stack.back()];
      if (!j.has_offset) fail(name, j.line, "joint '" + j.name + "' has no OFFSET");
      if (!j.end_site && !j.has_channels) fail(name, j.line, "joint '" + j.name + "' has no CHANNELS");
      stack.pop_back();
      if (stack.empty()) root_done = true;
    } else if (t.text == "{") {
      fail(name, t.line, "'{' without a ROOT, JOINT or End Site before it");
    } else {
      fail(name, t.line, "unexpected '" + t.text + "' in the hierarchy");
    }
  }
  if (!stack.empty())
    fail(name, joints[stack.back()].line,
         "unbalanced braces: the block of '" + joints[stack.back()].name + "' is not closed" +
             (motion_at ? " before MOTION" : " (the file ends)"));
  if (joints.empty()) fail(name, toks.empty() ? 1 : toks.back().line, "the hierarchy has no ROOT");
  if (!motion_at) fail(name, line, "no MOTION section (the file ends after the hierarchy)");

  // MOTION: "Frames: N", "Frame Time: T", then N lines of values.
  int total_channels = 0;
  for (const JointSpec& j : joints) total_channels += static_cast<int>(j.channels.size());
  auto next_line = [&](std::vector<std::pair<const char*, const char*>>& w) -> bool {
    while (p < end) {
      const char* nl = static_cast<const char*>(std::memchr(p, '\n', static_cast<size_t>(end - p)));
      const char* le = nl ? nl : end;
      ++line;
      split_words(p, le, w);
      p = nl ? nl + 1 : end;
      if (!w.empty()) return true;
    }
    return false;
  };
  auto word = [](const std::pair<const char*, const char*>& w) { return std::string(w.first, w.second); };
  p = motion_at;
  line = motion_line;
  if (!next_line(words) || words.size() != 2 || word(words[0]) != "Frames:")
    fail(name, line, "expected 'Frames: N' after MOTION");
  double nf = 0;
  if (!parse_float(words[1].first, words[1].second, &nf) || nf != std::floor(nf) || nf < 0 || nf > 1e8)
    fail(name, line, "Frames: '" + word(words[1]) + "' is not a frame count");
  if (nf == 0) fail(name, line, "Frames: 0; a motion needs at least one frame");
  const int frames = static_cast<int>(nf);
  if (!next_line(words) || words.size() != 3 || word(words[0]) != "Frame" || word(words[1]) != "Time:")
    fail(name, line, "expected 'Frame Time: SECONDS' after the Frames line");
  double ft = 0;
  if (!parse_float(words[2].first, words[2].second, &ft) || !std::isfinite(ft) || !(ft > 0) || ft > 10)
    fail(name, line, "Frame Time: '" + word(words[2]) + "' is not a frame period in (0, 10] s");

  BvhClip out;
  out.frame_time = ft;
  for (int c : joints[0].channels)
    out.root_channels.push_back(std::string(1, "XYZ"[c % 3]) + (c < 3 ? "position" : "rotation"));
  // Joints of the output (End Sites optional) and their source index.
  std::vector<int> kept, out_index(joints.size(), -1);
  std::set<std::string> names;
  for (size_t j = 0; j < joints.size(); ++j) {
    if (joints[j].end_site && !opt.keep_end_sites) continue;
    std::string n = joints[j].name;
    if (joints[j].end_site)
      for (int k = 2; names.count(n); ++k) n = joints[j].name + std::to_string(k);
    if (!names.insert(n).second) fail(name, joints[j].line, "joint name '" + n + "' appears twice");
    out_index[j] = static_cast<int>(kept.size());
    kept.push_back(static_cast<int>(j));
    out.skeleton.names.push_back(n);
    out.skeleton.parents.push_back(joints[j].parent < 0 ? -1 : out_index[joints[j].parent]);
    out.skeleton.offsets.push_back(j == 0 ? Vec3{0, 0, 0}
                                          : Vec3{static_cast<float>(joints[j].offset[0] * opt.scale),
                                                 static_cast<float>(joints[j].offset[1] * opt.scale),
                                                 static_cast<float>(joints[j].offset[2] * opt.scale)});
  }
  const int J = out.skeleton.joints();
  SkeletonMotion& m = out.motion;
  m.fps = static_cast<float>(1.0 / ft);
  m.frames = frames;
  m.root_translation.assign(static_cast<size_t>(frames) * 3, 0.f);
  m.rotations.assign(static_cast<size_t>(frames) * J * 4, 0.f);
  std::vector<double> values(static_cast<size_t>(total_channels));
  for (int f = 0; f < frames; ++f) {
    if (!next_line(words))
      fail(name, line, "the file ends after " + std::to_string(f) + " of " + std::to_string(frames) + " frames (truncated?)");
    if (words.size() != static_cast<size_t>(total_channels))
      fail(name, line, "frame " + std::to_string(f) + " has " + std::to_string(words.size()) + " values, the CHANNELS declare " +
                           std::to_string(total_channels));
    for (int k = 0; k < total_channels; ++k) {
      if (!parse_float(words[k].first, words[k].second, &values[k]))
        fail(name, line, "value " + std::to_string(k + 1) + " '" + word(words[k]) + "' is not a number");
      if (!std::isfinite(values[k])) fail(name, line, "value " + std::to_string(k + 1) + " is " + word(words[k]));
      if (std::fabs(values[k]) > kMaxValue)
        fail(name, line, "value " + std::to_string(k + 1) + " (" + word(words[k]) + ") is out of range (|v| <= 1e9)");
    }
    int col = 0;
    for (size_t j = 0; j < joints.size(); ++j) {
      const JointSpec& js = joints[j];
      int axes[3];
      float deg[3];
      int nrot = 0;
      double pos[3] = {js.offset[0], js.offset[1], js.offset[2]};
      for (int c : js.channels) {
        const double v = values[col++];
        if (c < 3) {
          pos[c] += v;
        } else {
          axes[nrot] = c - 3;
          deg[nrot++] = static_cast<float>(v);
        }
      }
      if (out_index[j] < 0) continue;
      const Quat q = quat_from_euler(axes, deg, nrot);
      std::memcpy(m.rotations.data() + (static_cast<size_t>(f) * J + out_index[j]) * 4, q.data(), sizeof q);
      if (j == 0)
        for (int a = 0; a < 3; ++a) m.root_translation[static_cast<size_t>(f) * 3 + a] = static_cast<float>(pos[a] * opt.scale);
    }
  }
  if (next_line(words)) fail(name, line, "more frame lines than 'Frames: " + std::to_string(frames) + "'");
  out.skeleton.validate();
  return out;
}

BvhClip read_bvh(const std::string& path, const BvhReadOptions& options) {
  std::string bytes = read_file(path);
  if (bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0x1f && static_cast<unsigned char>(bytes[1]) == 0x8b)
    bytes = inflate_gzip(path, bytes);
  return parse_bvh(bytes, path, options);
}

}  // namespace m2d
