#include "dance/motion.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/npy.h"
#include "dance/beat_detect.h"
#include "dance/motion_metrics.h"
#include "dance/skeleton_ops.h"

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
  // Music time the clip can play before the first knot / after the last one: its padding.
  double lead_in() const { return clip.front() * (music[1] - music[0]) / (clip[1] - clip[0]); }
  double lead_out(double clip_seconds) const {
    const size_t n = music.size();
    return std::max(0.0, clip_seconds - clip.back()) * (music[n - 1] - music[n - 2]) / (clip[n - 1] - clip[n - 2]);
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

std::vector<Segment> build_segments(const std::vector<PhraseChoice>& phrases, const DanceLibrary& lib,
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
    if (ph.pickup < 0 || ph.pickup > p - 1)
      throw Error(Status::bad_argument, "motion: phrase " + std::to_string(pi) + " has a pickup of " + std::to_string(ph.pickup) +
                                            " beats, not within [0, " + std::to_string(p - 1) + "]");
    // Beats before the dance's first one: danced from the dance's end, or held when the dance
    // is not longer than the pickup.
    const int first = ph.pickup;
    if (opt.time_warp && first > 0 && first < n) {
      Segment s;
      s.dance = ph.dance;
      for (int i = 0; i <= first; ++i) {
        s.music.push_back(bounds[i]);
        s.clip.push_back(d.beat_times[n - first + i]);
      }
      segs.push_back(std::move(s));
    }
    if (opt.time_warp) {
      for (int c = first; c < p; c += n) {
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
      for (double t = bounds[first]; t < bounds.back() - 1e-9; t += span) {
        const double t1 = std::min(t + span, bounds.back());
        segs.push_back({ph.dance, {t, t1}, {d.beat_times.front(), d.beat_times.front() + (t1 - t)}});
      }
    }
  }
  return segs;
}

// Which segment plays at t, and the crossfade partner with its weight (0 when none). By default
// the crossfade ends at the hand-over: the incoming clip's first beat, time-warped onto the
// hand-over's music beat, plays unblended (a crossfade across it adds the velocity of the pose
// change right where the dance should stop, and the detector loses that beat); the incoming
// clip's pose before its first beat comes from its own extrapolated warp, i.e. from the
// padding its clip carries before its beats.
struct Playing {
  size_t cur = 0;
  const Segment* other = nullptr;
  size_t other_index = 0;
  double w_other = 0;
};

// The crossfade window at a hand-over: [t - before, t + after] around it; windows[i] belongs to
// the hand-over from segment i to i + 1. Before the hand-over the incoming clip plays its padding
// (before its first beat), after it the outgoing one plays its own: where the incoming clip has
// less padding than the window needs, the rest of the window moves after the hand-over, as far
// as the outgoing clip's padding reaches, so no clip is held still while it fades.
struct Window {
  double before = 0, after = 0;
  double middle(double t) const { return t + 0.5 * (after - before); }
};

// The window of the hand-over from segment i to i + 1 for a crossfade `seconds` long.
Window blend_window(const std::vector<Segment>& segs, size_t i, const DanceLibrary& lib, const AssemblyOptions& opt,
                    double seconds) {
  const double after = opt.blend_after * seconds, before = seconds - after;
  Window w;
  w.before = std::min(before, segs[i + 1].lead_in());
  w.after = std::min(after + before - w.before, segs[i].lead_out(lib.phrase(segs[i].dance).duration()));
  return w;
}

std::vector<Window> blend_windows(const std::vector<Segment>& segs, const DanceLibrary& lib, const AssemblyOptions& opt) {
  std::vector<Window> out(segs.size());
  for (size_t i = 0; i + 1 < segs.size(); ++i) out[i] = blend_window(segs, i, lib, opt, opt.blend_seconds);
  return out;
}

Playing playing_at(const std::vector<Segment>& segs, const std::vector<Window>& win, double t, size_t& si) {
  while (si + 1 < segs.size() && t >= segs[si].end()) ++si;
  Playing p;
  p.cur = si;
  const Segment& cur = segs[si];
  if (si > 0 && t - cur.start() < win[si - 1].after) {
    const Window& w = win[si - 1];
    p.other_index = si - 1;
    p.w_other = 1 - smoothstep((t - cur.start() + w.before) / (w.before + w.after));
  } else if (si + 1 < segs.size() && cur.end() - t < win[si].before) {
    const Window& w = win[si];
    p.other_index = si + 1;
    p.w_other = smoothstep((t - cur.end() + w.before) / (w.before + w.after));
  }
  if (p.w_other > 0) p.other = &segs[p.other_index];
  return p;
}

// A floor-plane rigid transform: turn by yaw about y, then move by (x, z).
struct RootAlign {
  float yaw = 0, x = 0, z = 0;
};

struct Pose {
  std::vector<float> root, rot;  // [3], [J, 4]
};

void sample_segment(const DancePhrase& d, const Segment& s, double t, int joints, Pose& out) {
  out.root.resize(3);
  out.rot.resize(size_t(joints) * 4);
  sample_pose(d.motion, joints, s.clip_time(t), out.root.data(), out.rot.data());
}

void apply_align(const RootAlign& a, Pose& p) {
  const Quat q = quat_from_axis_angle({0, 1, 0}, a.yaw);
  const Vec3 r = quat_rotate(q, {p.root[0], p.root[1], p.root[2]});
  p.root = {r[0] + a.x, r[1], r[2] + a.z};
  const Quat r0 = quat_multiply(q, {p.rot[0], p.rot[1], p.rot[2], p.rot[3]});
  std::copy(r0.begin(), r0.end(), p.rot.begin());
}

// The facing yaw of a pose (from its hips) and its root.
float pose_yaw(const Skeleton& sk, const std::vector<int>& coco, const Pose& p) {
  SkeletonMotion one;
  one.frames = 1;
  one.root_translation = p.root;
  one.rotations = p.rot;
  const std::vector<float> fk = forward_kinematics(sk, one);
  auto at = [&](int j) { return Vec3{fk[j * 3], fk[j * 3 + 1], fk[j * 3 + 2]}; };
  return facing_yaw(at(coco[7]), at(coco[8]));
}

void blend_into(Pose& a, const Pose& b, double w_b) {
  if (w_b <= 0) return;
  const int joints = static_cast<int>(a.rot.size() / 4);
  for (int k = 0; k < 3; ++k) a.root[k] = static_cast<float>((1 - w_b) * a.root[k] + w_b * b.root[k]);
  for (int j = 0; j < joints; ++j) {
    const Quat q = quat_slerp({a.rot[j * 4], a.rot[j * 4 + 1], a.rot[j * 4 + 2], a.rot[j * 4 + 3]},
                              {b.rot[j * 4], b.rot[j * 4 + 1], b.rot[j * 4 + 2], b.rot[j * 4 + 3]}, static_cast<float>(w_b));
    std::copy(q.begin(), q.end(), a.rot.begin() + j * 4);
  }
}

// The alignment that puts segment `in`'s root and facing on segment `out`'s (aligned by
// `out_align`) at time tb.
RootAlign align_at(const Skeleton& sk, const std::vector<int>& coco, const DanceLibrary& lib, const Segment& out,
                   const RootAlign& out_align, const Segment& in, double tb) {
  const int J = sk.joints();
  Pose out_pose, in_pose;
  sample_segment(lib.phrase(out.dance), out, tb, J, out_pose);
  apply_align(out_align, out_pose);
  sample_segment(lib.phrase(in.dance), in, tb, J, in_pose);
  RootAlign a;
  a.yaw = pose_yaw(sk, coco, out_pose) - pose_yaw(sk, coco, in_pose);
  a.yaw = static_cast<float>(std::remainder(a.yaw, 2 * M_PI));
  const Vec3 r = quat_rotate(quat_from_axis_angle({0, 1, 0}, a.yaw), {in_pose.root[0], in_pose.root[1], in_pose.root[2]});
  a.x = out_pose.root[0] - r[0];
  a.z = out_pose.root[2] - r[2];
  return a;
}

// The largest root step (m/s) of the crossfade from `out` to `in` (aligned by out_align,
// in_align) in the frames next to the hand-over and next to the middle of the window, sampled
// at kFitFps: where the blend moves the root most (where its weight changes fastest, and where
// the incoming clip takes over), the frames m2d-eval measures a boundary by.
constexpr double kFitFps = 60;

double window_root_step(const DanceLibrary& lib, int joints, const Segment& out, const RootAlign& out_align,
                        const Segment& in, const RootAlign& in_align, const Window& w) {
  const double tb = out.end();  // the hand-over (a capped phrase may end before the next one starts)
  Pose a, b;
  auto root_at = [&](int f) {
    const double t = f / kFitFps;
    sample_segment(lib.phrase(out.dance), out, t, joints, a);
    apply_align(out_align, a);
    sample_segment(lib.phrase(in.dance), in, t, joints, b);
    apply_align(in_align, b);
    const double wi = w.before + w.after > 0 ? smoothstep((t - tb + w.before) / (w.before + w.after)) : (t >= tb ? 1 : 0);
    Vec3 r;
    for (int k = 0; k < 3; ++k) r[k] = static_cast<float>((1 - wi) * a.root[k] + wi * b.root[k]);
    return r;
  };
  double worst = 0;
  for (double t : {tb, w.middle(tb)}) {
    const int fc = static_cast<int>(std::lround(t * kFitFps));
    Vec3 prev = root_at(fc - 2);
    for (int f = fc - 1; f <= fc + 1; ++f) {
      const Vec3 r = root_at(f);
      worst = std::max(worst, std::hypot(std::hypot(r[0] - prev[0], r[1] - prev[1]), r[2] - prev[2]) * kFitFps);
      prev = r;
    }
  }
  return worst;
}


// The coco13 front view of frames [f0, f1) at fps: each clip seen from the front as stored
// (facing +z) and, in a crossfade, the two clips' positions blended linearly (a slerp of
// un-aligned roots would swing the figure round during the blend). [f1 - f0, 13, 3].
std::vector<float> front_view(const Skeleton& sk, const std::vector<int>& coco, const DanceLibrary& lib,
                              const std::vector<Segment>& segs, const std::vector<Window>& win, int f0, int f1, float fps) {
  const int J = sk.joints();
  SkeletonMotion front, other;
  front.fps = other.fps = fps;
  front.frames = other.frames = f1 - f0;
  front.root_translation.assign(size_t(front.frames) * 3, 0.f);
  front.rotations.assign(size_t(front.frames) * J * 4, 0.f);
  other.root_translation = front.root_translation;
  other.rotations = front.rotations;
  std::vector<float> w_other(static_cast<size_t>(front.frames), 0.f);
  size_t si = 0;
  Pose a, b;
  for (int f = f0; f < f1; ++f) {
    const double t = f / static_cast<double>(fps);
    const Playing pl = playing_at(segs, win, t, si);
    sample_segment(lib.phrase(segs[pl.cur].dance), segs[pl.cur], t, J, a);
    if (pl.other) {
      sample_segment(lib.phrase(pl.other->dance), *pl.other, t, J, b);
      w_other[f - f0] = static_cast<float>(pl.w_other);
    } else {
      b = a;
    }
    const size_t k = size_t(f - f0);
    std::copy(a.root.begin(), a.root.end(), front.root_translation.begin() + k * 3);
    std::copy(a.rot.begin(), a.rot.end(), front.rotations.begin() + k * J * 4);
    std::copy(b.root.begin(), b.root.end(), other.root_translation.begin() + k * 3);
    std::copy(b.rot.begin(), b.rot.end(), other.rotations.begin() + k * J * 4);
  }
  std::vector<float> out = coco13_positions(sk, coco, forward_kinematics(sk, front), front.frames);
  const std::vector<float> o = coco13_positions(sk, coco, forward_kinematics(sk, other), front.frames);
  for (int f = 0; f < front.frames; ++f) {
    const float w = w_other[f];
    if (w <= 0) continue;
    for (int k = 0; k < kCoco13Joints * 3; ++k) {
      const size_t x = size_t(f) * kCoco13Joints * 3 + k;
      out[x] = (1 - w) * out[x] + w * o[x];
    }
  }
  return out;
}

// blend_by_beats: how well the dance's stops near hand-over tb match the music beats with the
// crossfade windows `win`: the SPEC §7 detector runs on the front view (x, y) of
// [tb - kBeatStretch, tb + kBeatStretch] at kFitFps, and the stops within [tb - kBeatNear,
// tb + kBeatNear] count +1 within 0.1 s of a music beat (m2d-eval's hit tolerance), -1 otherwise.
constexpr double kBeatStretch = 1.5, kBeatNear = 0.5;

int beat_match(const Skeleton& sk, const std::vector<int>& coco, const DanceLibrary& lib, const std::vector<Segment>& segs,
               const std::vector<Window>& win, double tb, const std::vector<double>& music) {
  const int f0 = std::max(0, static_cast<int>(std::floor((tb - kBeatStretch) * kFitFps)));
  const int f1 = static_cast<int>(std::ceil((tb + kBeatStretch) * kFitFps));
  const std::vector<float> p3 = front_view(sk, coco, lib, segs, win, f0, f1, static_cast<float>(kFitFps));
  const int frames = f1 - f0;
  std::vector<float> p2(size_t(frames) * kCoco13Joints * 2);
  for (size_t i = 0; i < size_t(frames) * kCoco13Joints; ++i) {
    p2[2 * i] = p3[3 * i];
    p2[2 * i + 1] = p3[3 * i + 1];
  }
  int score = 0;
  for (double d : detect_dance_beats(p2.data(), frames, kCoco13Joints, static_cast<float>(kFitFps), DanceBeatConfig{})) {
    const double t = d + f0 / kFitFps;
    if (std::abs(t - tb) > kBeatNear) continue;
    const auto it = std::lower_bound(music.begin(), music.end(), t - 0.1);
    score += (it != music.end() && *it <= t + 0.1) ? 1 : -1;
  }
  return score;
}
}  // namespace

void AssemblyOptions::validate() const {
  if (!(fps > 0 && fps <= 240)) throw Error(Status::bad_argument, "motion: fps = " + std::to_string(fps) + " is not in (0, 240]");
  if (!(blend_seconds >= 0 && blend_seconds <= 2))
    throw Error(Status::bad_argument, "motion: blend = " + std::to_string(blend_seconds) + " s is not in [0, 2]");
  if (!(blend_after >= 0 && blend_after <= 1))
    throw Error(Status::bad_argument, "motion: blend_after = " + std::to_string(blend_after) + " is not in [0, 1]");
}

std::vector<PhraseChoice> phrase_choices(const Choreography& c) {
  std::vector<PhraseChoice> out;
  for (const ChoreographyPhrase& p : c.phrases) out.push_back({p.beats, p.end, p.dance_index});
  return out;
}

SkeletalAssembly assemble_skeleton_motion(const std::vector<PhraseChoice>& phrases, double duration,
                                          const DanceLibrary& lib, const AssemblyOptions& opt) {
  lib.require_rotations("skeletal motion assembly");
  const std::vector<Segment> segs = build_segments(phrases, lib, opt);
  const Skeleton& sk = lib.rig();
  const std::vector<int>& coco = lib.coco13_joints();
  const int J = sk.joints();

  // Root alignment, segment by segment: at each hand-over the incoming clip is turned and moved
  // so that its root's floor position and its facing equal the outgoing clip's in the middle of
  // the crossfade, where the blend weight changes fastest (aligned at one end of it instead, the
  // two roots drift apart towards the middle, and the weight's change moves the root by that).
  std::vector<Window> win = blend_windows(segs, lib, opt);
  std::vector<RootAlign> align(segs.size());
  // The yardstick of blend_fit and blend_by_beats: the clips' own root-step p99, over the dances
  // the assembly uses.
  double clip_root_p99 = 0;
  if ((opt.blend_fit || opt.blend_by_beats) && segs.size() > 1) {
    std::vector<int> used;
    std::vector<double> steps;
    for (const Segment& s : segs) {
      if (std::find(used.begin(), used.end(), s.dance) != used.end()) continue;
      used.push_back(s.dance);
      const std::vector<double> r = root_speeds(lib.phrase(s.dance).motion);
      steps.insert(steps.end(), r.begin(), r.end());
    }
    clip_root_p99 = spread(steps).p99;
  }
  std::vector<double> music;
  if (opt.blend_by_beats) {
    for (const PhraseChoice& p : phrases) music.insert(music.end(), p.beats.begin(), p.beats.end());
    std::sort(music.begin(), music.end());
  }
  auto aligned = [&](size_t i, const Window& w) {
    return opt.align_roots ? align_at(sk, coco, lib, segs[i - 1], align[i - 1], segs[i], w.middle(segs[i - 1].end())) : RootAlign{};
  };
  for (size_t i = 1; i < segs.size(); ++i) {
    bool chosen = false;
    if (opt.blend_by_beats) {
      // Longest first, replaced only by a strictly better match: ties go to the longest.
      const double tb = segs[i - 1].end();
      int best = 0;
      for (double share : {1.0, 0.8, 0.6, 0.4}) {
        const Window w = blend_window(segs, i - 1, lib, opt, share * opt.blend_seconds);
        const RootAlign a = aligned(i, w);
        if (window_root_step(lib, J, segs[i - 1], align[i - 1], segs[i], a, w) > clip_root_p99) continue;
        std::vector<Window> trial = win;
        trial[i - 1] = w;
        const int score = beat_match(sk, coco, lib, segs, trial, tb, music);
        if (!chosen || score > best) {
          win[i - 1] = w;
          align[i] = a;
          best = score;
          chosen = true;
        }
      }
    }
    if (chosen) continue;
    if (opt.blend_fit) {
      // Longest first: the first within the clips' p99 wins, else the full window stays (a shorter
      // one puts more of the dance's stops off the beat where its beat marks are off them).
      for (double share : {1.0, 0.8, 0.6}) {
        const Window w = blend_window(segs, i - 1, lib, opt, share * opt.blend_seconds);
        const RootAlign a = aligned(i, w);
        if (share == 1.0) {
          win[i - 1] = w;
          align[i] = a;
        }
        if (window_root_step(lib, J, segs[i - 1], align[i - 1], segs[i], a, w) <= clip_root_p99) {
          win[i - 1] = w;
          align[i] = a;
          break;
        }
      }
    } else if (opt.align_roots) {
      align[i] = aligned(i, win[i - 1]);
    }
  }

  SkeletalAssembly out;
  out.skeleton = sk;
  for (size_t i = 1; i < segs.size(); ++i) {
    out.boundaries.push_back(segs[i].start());
    out.crossfade_middles.push_back(win[i - 1].middle(segs[i - 1].end()));
  }
  SkeletonMotion& m = out.motion;
  m.fps = opt.fps;
  m.frames = std::max(1, static_cast<int>(std::ceil(duration * opt.fps)));
  m.root_translation.assign(size_t(m.frames) * 3, 0.f);
  m.rotations.assign(size_t(m.frames) * J * 4, 0.f);
  size_t si = 0;
  Pose a, b;
  for (int f = 0; f < m.frames; ++f) {
    const double t = f / static_cast<double>(opt.fps);
    const Playing pl = playing_at(segs, win, t, si);
    sample_segment(lib.phrase(segs[pl.cur].dance), segs[pl.cur], t, J, a);
    apply_align(align[pl.cur], a);
    if (pl.other) {
      sample_segment(lib.phrase(pl.other->dance), *pl.other, t, J, b);
      apply_align(align[pl.other_index], b);
      blend_into(a, b, pl.w_other);
    }
    if (opt.in_place) a.root[0] = a.root[2] = 0;
    std::copy(a.root.begin(), a.root.end(), m.root_translation.begin() + size_t(f) * 3);
    std::copy(a.rot.begin(), a.rot.end(), m.rotations.begin() + size_t(f) * J * 4);
  }
  out.positions.fps = opt.fps;
  out.positions.frames = m.frames;
  out.positions.joints = kCoco13Joints;
  out.positions.positions = front_view(sk, coco, lib, segs, win, 0, m.frames, opt.fps);
  return out;
}

std::vector<double> assembly_boundaries(const std::vector<PhraseChoice>& phrases, const DanceLibrary& lib,
                                        const AssemblyOptions& opt) {
  const std::vector<Segment> segs = build_segments(phrases, lib, opt);
  std::vector<double> out;
  for (size_t i = 1; i < segs.size(); ++i) out.push_back(segs[i].start());
  return out;
}

Motion assemble_motion(const std::vector<PhraseChoice>& phrases, double duration, const DanceLibrary& lib,
                       const AssemblyOptions& opt) {
  if (lib.has_rotations()) return assemble_skeleton_motion(phrases, duration, lib, opt).positions;
  const std::vector<Segment> segs = build_segments(phrases, lib, opt);
  Motion m;
  m.fps = opt.fps;
  m.joints = lib.phrase(0).data.joints;
  m.frames = std::max(1, static_cast<int>(std::ceil(duration * opt.fps)));
  m.positions.assign(static_cast<size_t>(m.frames) * m.joints * 3, 0.f);
  const std::vector<Window> win = blend_windows(segs, lib, opt);
  std::vector<float> b(m.joints * 3);
  size_t si = 0;
  for (int f = 0; f < m.frames; ++f) {
    const double t = f / static_cast<double>(opt.fps);
    const Playing pl = playing_at(segs, win, t, si);
    float* dst = m.positions.data() + static_cast<size_t>(f) * m.joints * 3;
    sample_clip(lib.phrase(segs[pl.cur].dance), segs[pl.cur].clip_time(t), dst);
    if (pl.other) {
      sample_clip(lib.phrase(pl.other->dance), pl.other->clip_time(t), b.data());
      for (int k = 0; k < m.joints * 3; ++k) dst[k] = static_cast<float>((1 - pl.w_other) * dst[k] + pl.w_other * b[k]);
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
