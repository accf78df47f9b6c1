#include "dance/motion.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/npy.h"

namespace m2d {
namespace {

// A piece of the timeline where one clip plays: music knots map onto clip knots, piecewise
// linear, extrapolated with the end slopes (the clips carry padding around their beats, which
// is what the crossfade plays).
struct Segment {
  int dance = 0;
  std::vector<double> music, clip;  // knots, same length >= 2, both increasing
  double start() const { return music.front(); }
  double end() const { return music.back(); }
  double clip_time(double t) const {
    size_t i = std::upper_bound(music.begin(), music.end(), t) - music.begin();
    i = std::min(std::max<size_t>(i, 1), music.size() - 1);
    const double slope = (clip[i] - clip[i - 1]) / (music[i] - music[i - 1]);
    return clip[i - 1] + (t - music[i - 1]) * slope;
  }
};

void sample_clip(const DancePhrase& p, double clip_time, float* dst) {
  const DanceClip& c = p.data;
  double f = clip_time * p.frame_rate;
  f = std::min(std::max(f, 0.0), static_cast<double>(c.frames - 1));
  const int f0 = static_cast<int>(std::floor(f));
  const int f1 = std::min(f0 + 1, c.frames - 1);
  const float w = static_cast<float>(f - f0);
  const float* a = c.frame(f0);
  const float* b = c.frame(f1);
  for (int k = 0; k < c.joints * 3; ++k) dst[k] = a[k] + w * (b[k] - a[k]);
}

double smoothstep(double x) {
  x = std::min(std::max(x, 0.0), 1.0);
  return x * x * (3 - 2 * x);
}

}  // namespace

void AssemblyOptions::validate() const {
  if (!(fps > 0 && fps <= 240)) throw Error(Status::bad_argument, "motion: fps = " + std::to_string(fps) + " is not in (0, 240]");
  if (!(blend_seconds >= 0 && blend_seconds <= 2))
    throw Error(Status::bad_argument, "motion: blend = " + std::to_string(blend_seconds) + " s is not in [0, 2]");
}

std::vector<PhraseChoice> phrase_choices(const Choreography& c) {
  std::vector<PhraseChoice> out;
  for (const ChoreographyPhrase& p : c.phrases) out.push_back({p.beats, p.end, p.dance_index});
  return out;
}

Motion assemble_motion(const std::vector<PhraseChoice>& phrases, double duration, const DanceLibrary& lib,
                       const AssemblyOptions& opt) {
  opt.validate();
  if (phrases.empty()) throw Error(Status::bad_argument, "motion: no phrases to assemble");
  std::vector<Segment> segs;
  for (size_t pi = 0; pi < phrases.size(); ++pi) {
    const PhraseChoice& ph = phrases[pi];
    if (ph.dance < 0 || ph.dance >= lib.size())
      throw Error(Status::bad_argument, "motion: phrase " + std::to_string(pi) + " names dance " + std::to_string(ph.dance) +
                                            ", library '" + lib.dir() + "' has " + std::to_string(lib.size()));
    if (ph.beats.empty() || !(ph.end > ph.beats.back()))
      throw Error(Status::bad_argument, "motion: phrase " + std::to_string(pi) + " needs beats before its end");
    std::vector<double> bounds = ph.beats;
    bounds.push_back(ph.end);
    const DancePhrase& d = lib.phrase(ph.dance);
    const int n = d.beats;
    const int p = static_cast<int>(ph.beats.size());
    if (opt.time_warp) {
      for (int c = 0; c < p; c += n) {
        const int len = std::min(n, p - c);
        Segment s;
        s.dance = ph.dance;
        for (int i = 0; i <= len; ++i) {
          s.music.push_back(bounds[c + i]);
          s.clip.push_back(d.beat_times[i]);
        }
        segs.push_back(std::move(s));
      }
    } else {
      const double span = d.beat_times.back() - d.beat_times.front();
      for (double t = bounds.front(); t < bounds.back() - 1e-9; t += span) {
        const double t1 = std::min(t + span, bounds.back());
        segs.push_back({ph.dance, {t, t1}, {d.beat_times.front(), d.beat_times.front() + (t1 - t)}});
      }
    }
  }

  Motion m;
  m.fps = opt.fps;
  m.joints = lib.phrase(0).data.joints;
  m.frames = std::max(1, static_cast<int>(std::ceil(duration * opt.fps)));
  m.positions.assign(static_cast<size_t>(m.frames) * m.joints * 3, 0.f);
  const double h = 0.5 * opt.blend_seconds;
  std::vector<float> a(m.joints * 3), b(m.joints * 3);
  size_t si = 0;
  for (int f = 0; f < m.frames; ++f) {
    const double t = f / static_cast<double>(opt.fps);
    while (si + 1 < segs.size() && t >= segs[si].end()) ++si;
    float* dst = m.positions.data() + static_cast<size_t>(f) * m.joints * 3;
    const Segment& cur = segs[si];
    sample_clip(lib.phrase(cur.dance), cur.clip_time(t), dst);
    // Crossfade centred on each joint: the neighbour's pose comes from its own extrapolated
    // warp, i.e. from the padding its clip carries beyond its beats.
    const Segment* other = nullptr;
    double w_other = 0;
    if (h > 0 && si > 0 && t - cur.start() < h) {
      other = &segs[si - 1];
      w_other = 1 - smoothstep((t - cur.start() + h) / (2 * h));
    } else if (h > 0 && si + 1 < segs.size() && cur.end() - t < h) {
      other = &segs[si + 1];
      w_other = smoothstep((t - cur.end() + h) / (2 * h));
    }
    if (other && w_other > 0) {
      sample_clip(lib.phrase(other->dance), other->clip_time(t), b.data());
      for (int k = 0; k < m.joints * 3; ++k) dst[k] = static_cast<float>((1 - w_other) * dst[k] + w_other * b[k]);
    }
  }
  return m;
}

std::vector<float> project_2d(const Motion& m) {
  std::vector<float> out(static_cast<size_t>(m.frames) * m.joints * 2);
  for (size_t i = 0; i < static_cast<size_t>(m.frames) * m.joints; ++i) {
    out[2 * i] = m.positions[3 * i];
    out[2 * i + 1] = m.positions[3 * i + 1];
  }
  return out;
}

void write_motion_npy(const std::string& path, const Motion& m) {
  npy_write_f32(path, m.positions.data(), {m.frames, m.joints, 3});
}

void write_motion_2d_npy(const std::string& path, const Motion& m) {
  const std::vector<float> p = project_2d(m);
  npy_write_f32(path, p.data(), {m.frames, m.joints, 2});
}

std::string motion_to_bvh(const Motion& m, const std::vector<std::string>& names, const std::vector<int>& parents) {
  constexpr double kUnits = 100;  // 1/100 body height: viewers expect numbers of centimetre size
  const int nj = m.joints;
  auto joint_pos = [&](int f, int j, int axis) -> double {
    const float* p = m.positions.data() + (static_cast<size_t>(f) * nj + j) * 3;
    return p[axis];
  };
  auto pelvis = [&](int f, int axis) { return 0.5 * (joint_pos(f, 7, axis) + joint_pos(f, 8, axis)); };
  auto parent_pos = [&](int f, int j, int axis) {
    return parents[j] < 0 ? pelvis(f, axis) : joint_pos(f, parents[j], axis);
  };
  std::string out = "HIERARCHY\nROOT pelvis\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zposition\n";
  char buf[256];
  // Depth-first over the tree given by parents (children listed in joint order).
  std::vector<std::vector<int>> children(nj + 1);  // slot nj = the root
  for (int j = 0; j < nj; ++j) children[parents[j] < 0 ? nj : parents[j]].push_back(j);
  std::vector<int> order;
  std::function<void(int, int)> emit;
  emit = [&](int j, int depth) {
    const std::string ind(depth * 2, ' ');
    order.push_back(j);
    std::snprintf(buf, sizeof buf, "%sJOINT %s\n%s{\n%s  OFFSET %.4f %.4f %.4f\n%s  CHANNELS 3 Xposition Yposition Zposition\n",
                  ind.c_str(), names[j].c_str(), ind.c_str(), ind.c_str(), kUnits * (joint_pos(0, j, 0) - parent_pos(0, j, 0)),
                  kUnits * (joint_pos(0, j, 1) - parent_pos(0, j, 1)), kUnits * (joint_pos(0, j, 2) - parent_pos(0, j, 2)),
                  ind.c_str());
    out += buf;
    if (children[j].empty()) {
      out += ind + "  End Site\n" + ind + "  {\n" + ind + "    OFFSET 0 0 0\n" + ind + "  }\n";
    }
    for (int c : children[j]) emit(c, depth + 1);
    out += ind + "}\n";
  };
  for (int c : children[nj]) emit(c, 1);
  out += "}\nMOTION\n";
  std::snprintf(buf, sizeof buf, "Frames: %d\nFrame Time: %.6f\n", m.frames, 1.0 / m.fps);
  out += buf;
  for (int f = 0; f < m.frames; ++f) {
    std::snprintf(buf, sizeof buf, "%.4f %.4f %.4f", kUnits * pelvis(f, 0), kUnits * pelvis(f, 1), kUnits * pelvis(f, 2));
    out += buf;
    for (int j : order) {
      std::snprintf(buf, sizeof buf, " %.4f %.4f %.4f", kUnits * (joint_pos(f, j, 0) - parent_pos(f, j, 0)),
                    kUnits * (joint_pos(f, j, 1) - parent_pos(f, j, 1)), kUnits * (joint_pos(f, j, 2) - parent_pos(f, j, 2)));
      out += buf;
    }
    out += "\n";
  }
  return out;
}

void write_motion_bvh(const std::string& path, const Motion& m, const DanceLibrary& lib) {
  if (lib.skeleton() != "coco13")
    throw Error(Status::unsupported, path + ": BVH output knows the coco13 skeleton only, library has '" + lib.skeleton() + "'");
  write_file_atomic(path, motion_to_bvh(m, coco13_joint_names(), coco13_parents()));
}

std::vector<float> read_motion_2d(const std::string& path, int* frames, int* joints) {
  NpyArray a = npy_read(path);
  if (a.shape.size() != 3 || (a.shape[2] != 2 && a.shape[2] != 3) || a.shape[0] < 1 || a.shape[1] < 1)
    throw Error(Status::bad_file, path + ": motion must be [frames, joints, 2 or 3] joint positions");
  *frames = static_cast<int>(a.shape[0]);
  *joints = static_cast<int>(a.shape[1]);
  std::vector<float> v = a.to_float();
  if (a.shape[2] == 2) return v;
  Motion m;
  m.frames = *frames;
  m.joints = *joints;
  m.positions = std::move(v);
  return project_2d(m);
}

}  // namespace m2d
