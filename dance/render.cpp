#include "dance/render.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "common/error.h"

namespace m2d {
namespace {

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char ch : s) {
    switch (ch) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += ch;
    }
  }
  return out;
}

std::string fmt(const char* f, double a) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, a);
  return buf;
}

// One colour per dance style, stable across songs (hash of the name into a fixed palette).
const char* style_colour(const std::string& style) {
  static const char* palette[] = {"#e4572e", "#29335c", "#f3a712", "#669bbc", "#a8c686", "#8e44ad", "#17bebb", "#d35400"};
  size_t h = 0;
  for (char c : style) h = h * 31 + static_cast<unsigned char>(c);
  return palette[h % 8];
}

std::string audio_mime(const std::string& path) {
  std::string ext = path.substr(path.find_last_of('.') + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  static const std::map<std::string, std::string> mimes = {
      {"ogg", "audio/ogg"}, {"oga", "audio/ogg"}, {"flac", "audio/flac"}, {"wav", "audio/wav"},
      {"mp3", "audio/mpeg"}, {"opus", "audio/ogg"}, {"m4a", "audio/mp4"}};
  auto it = mimes.find(ext);
  return it == mimes.end() ? "application/octet-stream" : it->second;
}

}  // namespace

std::string base64_encode(const std::string& in) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const uint32_t v = (uint8_t(in[i]) << 16) | (uint8_t(in[i + 1]) << 8) | uint8_t(in[i + 2]);
    out += t[v >> 18], out += t[(v >> 12) & 63], out += t[(v >> 6) & 63], out += t[v & 63];
  }
  if (i + 1 == in.size()) {
    const uint32_t v = uint8_t(in[i]) << 16;
    out += t[v >> 18], out += t[(v >> 12) & 63], out += "==";
  } else if (i + 2 == in.size()) {
    const uint32_t v = (uint8_t(in[i]) << 16) | (uint8_t(in[i + 1]) << 8);
    out += t[v >> 18], out += t[(v >> 12) & 63], out += t[(v >> 6) & 63], out += '=';
  }
  return out;
}

std::vector<float> peak_envelope(const std::vector<float>& x, int hop) {
  std::vector<float> out;
  if (hop <= 0) return out;
  for (size_t i = 0; i < x.size(); i += hop) {
    float m = 0;
    for (size_t j = i; j < std::min(x.size(), i + hop); ++j) m = std::max(m, std::fabs(x[j]));
    out.push_back(std::min(m, 1.f));
  }
  return out;
}

std::string render_timeline_svg(const Choreography& c, const DanceLibrary& lib, const TimelineInput& in) {
  const double dur = std::max(c.duration, c.phrases.empty() ? 1.0 : c.phrases.back().end);
  const double px = std::max(80.0, 900.0 / std::max(dur, 1e-3));
  const double width = 40 + dur * px + 20;
  const double wave_y = 50, wave_h = 80, beat_y = 140, phr_y = 160, phr_h = 70, dance_y = 240, dance_h = 24;
  auto x = [&](double t) { return 40 + t * px; };
  std::string s;
  s += "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + fmt("%.0f", width) + "\" height=\"320\" font-family=\"sans-serif\" font-size=\"11\">\n";
  s += "<title>" + xml_escape(c.song) + ": m2d choreography</title>\n";
  s += "<rect width=\"100%\" height=\"100%\" fill=\"#fbfbf8\"/>\n";
  s += "<text x=\"40\" y=\"20\" font-size=\"14\" font-weight=\"bold\">" + xml_escape(c.song) + "</text>\n";
  s += "<text x=\"40\" y=\"36\" fill=\"#555\">" + xml_escape("model " + c.model.id + ", " + fmt("%.1f", c.tempo) + " BPM, " +
                                                              std::to_string(c.beats.size()) + " beats, " +
                                                              std::to_string(c.phrases.size()) + " phrases, " + c.decoding +
                                                              (c.meter > 0 ? ", " + std::to_string(c.meter) + " beats per bar (" +
                                                                                 c.beat_tracker + " beats)"
                                                                           : std::string())) +
       "</text>\n";
  // Waveform as a filled min/max band.
  if (!in.envelope.empty()) {
    std::string pts;
    const size_t n = in.envelope.size();
    const size_t step = std::max<size_t>(1, static_cast<size_t>(n / (dur * px) + 0.5));
    std::vector<std::pair<double, double>> top;
    for (size_t i = 0; i < n; i += step) {
      float m = 0;
      for (size_t j = i; j < std::min(n, i + step); ++j) m = std::max(m, in.envelope[j]);
      top.push_back({x(i * in.envelope_hop), m});
    }
    for (auto& p : top) pts += fmt("%.1f,", p.first) + fmt("%.1f ", wave_y + wave_h / 2 - p.second * wave_h / 2);
    for (auto it = top.rbegin(); it != top.rend(); ++it)
      pts += fmt("%.1f,", it->first) + fmt("%.1f ", wave_y + wave_h / 2 + it->second * wave_h / 2);
    s += "<polygon class=\"waveform\" points=\"" + pts + "\" fill=\"#9aa5b1\"/>\n";
  }
  s += "<g class=\"beats\" stroke=\"#333\" stroke-width=\"1\">\n";
  for (double b : c.beats)
    s += "<line x1=\"" + fmt("%.1f", x(b)) + "\" x2=\"" + fmt("%.1f", x(b)) + "\" y1=\"" + fmt("%.0f", beat_y) + "\" y2=\"" +
         fmt("%.0f", beat_y + 12) + "\"/>\n";
  if (!c.downbeats.empty()) {  // bar lines through the waveform, downbeats as tall ticks numbered by bar
    s += "</g>\n<g class=\"bars\" stroke=\"#2c3e50\" stroke-width=\"1.5\">\n";
    for (size_t k = 0; k < c.downbeats.size(); ++k) {
      const double bx = x(c.downbeats[k]);
      s += "<line x1=\"" + fmt("%.1f", bx) + "\" x2=\"" + fmt("%.1f", bx) + "\" y1=\"" + fmt("%.0f", wave_y) + "\" y2=\"" +
           fmt("%.0f", beat_y + 16) + "\" stroke-opacity=\"0.35\"/>\n";
      s += "<line x1=\"" + fmt("%.1f", bx) + "\" x2=\"" + fmt("%.1f", bx) + "\" y1=\"" + fmt("%.0f", beat_y - 4) + "\" y2=\"" +
           fmt("%.0f", beat_y + 16) + "\"/>\n";
    }
  }
  s += "</g>\n<g class=\"fragments\" stroke=\"#c0392b\" stroke-width=\"1.5\" stroke-dasharray=\"4 3\">\n";
  for (double f : in.fragments)
    s += "<line x1=\"" + fmt("%.1f", x(f)) + "\" x2=\"" + fmt("%.1f", x(f)) + "\" y1=\"" + fmt("%.0f", wave_y) + "\" y2=\"" +
         fmt("%.0f", dance_y + dance_h) + "\"/>\n";
  s += "</g>\n<g class=\"phrases\">\n";
  for (size_t i = 0; i < c.phrases.size(); ++i) {
    const ChoreographyPhrase& p = c.phrases[i];
    const double x0 = x(p.start), w = std::max(1.0, x(p.end) - x0);
    const std::string style = p.dance_index >= 0 && p.dance_index < lib.size() ? lib.phrase(p.dance_index).style : "";
    s += "<rect x=\"" + fmt("%.1f", x0) + "\" y=\"" + fmt("%.0f", phr_y) + "\" width=\"" + fmt("%.1f", w) + "\" height=\"" +
         fmt("%.0f", phr_h) + "\" fill=\"" + (i % 2 ? "#e8eef4" : "#dde6ee") + "\" stroke=\"#7a8a99\"/>\n";
    s += "<text x=\"" + fmt("%.1f", x0 + 3) + "\" y=\"" + fmt("%.0f", phr_y + 14) + "\" font-weight=\"bold\">" +
         std::to_string(i + 1) + ": " + std::to_string(p.beats.size()) + " beats</text>\n";
    s += "<text x=\"" + fmt("%.1f", x0 + 3) + "\" y=\"" + fmt("%.0f", phr_y + 30) + "\">" + xml_escape(p.dance_name) + "</text>\n";
    s += "<text x=\"" + fmt("%.1f", x0 + 3) + "\" y=\"" + fmt("%.0f", phr_y + 46) + "\" fill=\"#555\">p = " +
         fmt("%.3f", p.probability) + "</text>\n";
    if (p.alternatives.size() > 1)
      s += "<text x=\"" + fmt("%.1f", x0 + 3) + "\" y=\"" + fmt("%.0f", phr_y + 62) + "\" fill=\"#777\">alt: " +
           xml_escape(p.alternatives[p.alternatives[0].dance_id == p.dance_id ? 1 : 0].dance_id) + "</text>\n";
    s += "<rect class=\"dance\" x=\"" + fmt("%.1f", x0) + "\" y=\"" + fmt("%.0f", dance_y) + "\" width=\"" + fmt("%.1f", w) +
         "\" height=\"" + fmt("%.0f", dance_h) + "\" fill=\"" + style_colour(style) + "\"><title>" +
         xml_escape(p.dance_id + " (" + style + ", " + std::to_string(p.dance_beats) + " beats)") + "</title></rect>\n";
    s += "<text x=\"" + fmt("%.1f", x0 + 3) + "\" y=\"" + fmt("%.0f", dance_y + 16) + "\" fill=\"white\">" + xml_escape(style) +
         "</text>\n";
  }
  s += "</g>\n<g class=\"axis\" fill=\"#333\">\n";
  for (int t = 0; t <= dur; t += 5)
    s += "<text x=\"" + fmt("%.1f", x(t)) + "\" y=\"290\">" + std::to_string(t) + " s</text><line x1=\"" + fmt("%.1f", x(t)) +
         "\" x2=\"" + fmt("%.1f", x(t)) + "\" y1=\"275\" y2=\"280\" stroke=\"#333\"/>\n";
  s += std::string("</g>\n<text x=\"40\" y=\"310\" fill=\"#777\">waveform, beats (ticks)") +
       (c.downbeats.empty() ? "" : ", bar lines (tall ticks on the downbeats)") +
       ", fragments (red dashes), phrases with the chosen dance, dance style</text>\n";
  s += "</svg>\n";
  return s;
}

std::string render_viewer_html(const Choreography& c, const DanceLibrary& lib, const Motion& motion, const ViewerInput& in) {
  using nlohmann::json;
  json data;
  data["song"] = c.song;
  data["fps"] = motion.fps;
  data["joints"] = motion.joints;
  data["frames"] = motion.frames;
  // 2D projection rounded to 1/1000 body height: invisible on screen, a third of the bytes.
  const std::vector<float> p2 = project_2d(motion);
  json pts = json::array();
  for (float v : p2) pts.push_back(std::round(v * 1000) / 1000);
  data["points"] = pts;
  json bones = json::array();
  for (auto [a, b] : coco13_bones()) bones.push_back({a, b});
  data["bones"] = bones;
  json choreo = json::parse(choreography_to_json(c));
  for (auto& p : choreo["phrases"]) {
    const int di = p["dance_index"].get<int>();
    p["style"] = di >= 0 && di < lib.size() ? lib.phrase(di).style : "";
  }
  data["choreography"] = choreo;
  std::string src;
  if (in.embed_audio) {
    src = "data:" + audio_mime(in.audio_path) + ";base64," + base64_encode(read_file(in.audio_path));
  } else {
    src = in.audio_href;
  }
  std::string payload = data.dump();
  // "</" inside a <script> would end it early.
  for (size_t pos = 0; (pos = payload.find("</", pos)) != std::string::npos; pos += 3) payload.replace(pos, 2, "<\\/");

  std::string h;
  h += "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" + xml_escape(c.song) + " - m2d</title>\n";
  h += R"CSS(<style>
body{font-family:sans-serif;margin:16px;background:#fbfbf8;color:#222}
#wrap{display:flex;gap:16px;align-items:flex-start}
canvas{background:#fff;border:1px solid #ccc}
#phrases{max-height:520px;overflow:auto;min-width:380px}
.phrase{border:1px solid #ccd;margin:3px 0;padding:4px 6px;border-radius:4px;cursor:pointer}
.phrase.current{background:#ffe9a8;border-color:#e0a000}
.alt{display:inline-block;margin:2px;padding:1px 5px;border:1px solid #aab;border-radius:3px;font-size:12px}
.alt.chosen{background:#29335c;color:#fff}
#status{color:#666;font-size:12px;margin-top:6px}
</style></head><body>
)CSS";
  h += "<h2>" + xml_escape(c.song) + "</h2>\n";
  h += "<p>model " + xml_escape(c.model.id) + " &middot; " + fmt("%.1f", c.tempo) + " BPM &middot; " +
       std::to_string(c.phrases.size()) + " phrases &middot; click an alternative to edit, then download the edited choreography.</p>\n";
  h += "<audio id=\"audio\" controls preload=\"auto\" src=\"" + xml_escape(src) + "\"></audio>\n";
  h += "<button id=\"play\">play / pause</button> <button id=\"download\">download edited choreography</button>\n";
  h += "<div id=\"wrap\"><div><canvas id=\"stage\" width=\"480\" height=\"520\"></canvas>\n";
  h += "<div id=\"status\" data-frames-drawn=\"0\" data-playing=\"false\" data-phrase=\"-1\">loading</div></div>\n";
  h += "<div id=\"phrases\"></div></div>\n";
  h += "<script id=\"m2d-data\" type=\"application/json\">" + payload + "</script>\n";
  h += R"JS(<script>
"use strict";
const D = JSON.parse(document.getElementById("m2d-data").textContent);
const C = D.choreography, audio = document.getElementById("audio");
const cv = document.getElementById("stage"), g = cv.getContext("2d"), status = document.getElementById("status");
const list = document.getElementById("phrases");
let framesDrawn = 0, clockStart = null, clockOffset = 0, current = -1, lastAudio = -1;
// A wall clock that follows the audio whenever the audio's own time moves: it keeps the figure
// dancing where the audio can't play (no device, autoplay refused, headless virtual time).
function now() {
  if (!audio.paused && audio.currentTime !== lastAudio && audio.currentTime > 0) {
    lastAudio = audio.currentTime; clockOffset = audio.currentTime;
    if (clockStart !== null) clockStart = performance.now();
  }
  if (clockStart === null) return clockOffset;
  return Math.min(C.duration, clockOffset + (performance.now() - clockStart) / 1000);
}
function playing() { return clockStart !== null; }
function start() {
  clockOffset = now(); clockStart = performance.now();
  const p = audio.play();
  if (p && p.catch) p.catch(() => {});
}
function stop() { clockOffset = now(); clockStart = null; audio.pause(); }
document.getElementById("play").onclick = () => playing() ? stop() : start();
C.phrases.forEach((p, i) => {
  const div = document.createElement("div");
  div.className = "phrase"; div.id = "phrase-" + i;
  const head = document.createElement("div");
  head.innerHTML = "<b>" + (i + 1) + "</b> " + p.start.toFixed(2) + "-" + p.end.toFixed(2) + " s, " + p.beats.length +
    " beats: <span class='name'></span> <small>(" + p.style + ", p=" + p.probability.toFixed(3) + ")</small>";
  head.querySelector(".name").textContent = p.dance_name;
  div.appendChild(head);
  p.alternatives.forEach(a => {
    const s = document.createElement("span");
    s.className = "alt" + (a.dance_id === p.dance_id ? " chosen" : "");
    s.textContent = a.dance_id + " " + a.probability.toFixed(3);
    s.onclick = (ev) => {
      ev.stopPropagation();
      p.dance_id = a.dance_id; p.dance_name = a.dance_name; p.probability = a.probability; p.edited = true;
      head.querySelector(".name").textContent = a.dance_name + " (edited)";
      div.querySelectorAll(".alt").forEach(x => x.classList.toggle("chosen", x === s));
    };
    div.appendChild(s);
  });
  div.onclick = () => { audio.currentTime = p.start; lastAudio = p.start; clockOffset = p.start; if (clockStart !== null) clockStart = performance.now(); };
  list.appendChild(div);
});
document.getElementById("download").onclick = () => {
  const out = JSON.parse(JSON.stringify(C));
  out.phrases.forEach(p => { delete p.style; delete p.edited; });
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([JSON.stringify(out, null, 1)], {type: "application/json"}));
  a.download = D.song + ".edited.json"; a.click();
};
function phraseAt(t) {
  for (let i = 0; i < C.phrases.length; ++i) if (t >= C.phrases[i].start && t < C.phrases[i].end) return i;
  // Past the end the last phrase stays lit: the figure holds its last pose.
  const n = C.phrases.length;
  return n && t >= C.phrases[n - 1].end ? n - 1 : -1;
}
function draw() {
  const t = now();
  const f = Math.max(0, Math.min(D.frames - 1, Math.floor(t * D.fps)));
  const J = D.joints, P = D.points, base = f * J * 2;
  const scale = 380, ox = cv.width / 2, oy = cv.height * 0.52;
  g.clearRect(0, 0, cv.width, cv.height);
  g.strokeStyle = "#ddd"; g.beginPath(); g.moveTo(0, oy + 0.5 * scale); g.lineTo(cv.width, oy + 0.5 * scale); g.stroke();
  const X = j => ox + P[base + 2 * j] * scale, Y = j => oy - P[base + 2 * j + 1] * scale;
  const pelvis = [(X(7) + X(8)) / 2, (Y(7) + Y(8)) / 2];
  g.lineWidth = 5; g.lineCap = "round"; g.strokeStyle = "#29335c";
  g.beginPath();
  for (const [a, b] of D.bones) {
    g.moveTo(a < 0 ? pelvis[0] : X(a), a < 0 ? pelvis[1] : Y(a));
    g.lineTo(b < 0 ? pelvis[0] : X(b), b < 0 ? pelvis[1] : Y(b));
  }
  g.stroke();
  g.fillStyle = "#e4572e"; g.beginPath(); g.arc(X(0), Y(0), 14, 0, 2 * Math.PI); g.fill();
  const k = phraseAt(t);
  if (k !== current) {
    if (current >= 0) document.getElementById("phrase-" + current).classList.remove("current");
    if (k >= 0) { const el = document.getElementById("phrase-" + k); el.classList.add("current"); }
    current = k;
  }
  g.fillStyle = "#333"; g.font = "14px sans-serif";
  g.fillText(t.toFixed(2) + " s" + (k >= 0 ? "  phrase " + (k + 1) + ": " + C.phrases[k].dance_name : ""), 10, 20);
  ++framesDrawn;
  status.dataset.framesDrawn = framesDrawn; status.dataset.playing = playing(); status.dataset.phrase = k;
  status.dataset.time = t.toFixed(3);
  status.textContent = "frame " + f + " / " + D.frames + (playing() ? " (playing)" : " (paused)");
}
// rAF stops in background tabs and some headless modes; a timer keeps the page honest.
function loop() { draw(); requestAnimationFrame(loop); }
requestAnimationFrame(loop);
setInterval(draw, 100);
start();  // at once: waiting for "load" loses the first seconds of a page carrying a long song
</script></body></html>
)JS";
  return h;
}

}  // namespace m2d
