#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <regex>

#include "common/atomic_file.h"
#include "dance/render.h"
#include "test_helpers.h"

using namespace m2d;

namespace {

struct Song {
  DanceLibrary lib = DanceLibrary::load(m2d_test::write_library("render", {{"a", "salsa", 4}, {"b", "modern", 8, 0.4}}));
  Choreography c;
  Motion motion;
  std::vector<float> samples;
  Song() {
    c.source = "song.wav";
    c.song = "song <&>";
    c.model = {"test", "test.m2dw", "xxh64:0000000000000001"};
    c.library = {lib.name(), "render", m2d::xxh64_checksum_text(lib.index_checksum())};
    c.sample_rate = 8000;
    c.duration = 6;
    c.tempo = 120;
    for (int i = 0; i < 10; ++i) c.beats.push_back(0.5 + 0.5 * i);
    for (int p = 0; p < 2; ++p) {
      ChoreographyPhrase q;
      q.beats.assign(c.beats.begin() + 5 * p, c.beats.begin() + 5 * p + 5);
      q.start = p == 0 ? 0.0 : q.beats.front();  // phrases tile the song from 0, as the cutter's do
      q.end = q.beats.back() + 0.5;
      q.dance_index = p;
      q.dance_id = lib.phrase(p).id;
      q.dance_name = lib.phrase(p).name;
      q.dance_beats = lib.phrase(p).beats;
      q.probability = 0.7f;
      q.alternatives = {{q.dance_id, q.dance_name, 0.7f}, {lib.phrase(1 - p).id, lib.phrase(1 - p).name, 0.3f}};
      c.phrases.push_back(q);
    }
    motion = assemble_motion(phrase_choices(c), c.duration, lib, AssemblyOptions{});
    for (int i = 0; i < 8000 * 6; ++i) samples.push_back(0.3f * std::sin(2 * M_PI * 440 * i / 8000.0) * (i % 4000 < 800));
  }
  // 16-bit mono PCM WAV.
  std::string wav() const {
    std::string out = "RIFF";
    auto u32 = [&](uint32_t v) { for (int k = 0; k < 4; ++k) out += static_cast<char>((v >> (8 * k)) & 255); };
    auto u16 = [&](uint16_t v) { out += static_cast<char>(v & 255), out += static_cast<char>(v >> 8); };
    u32(36 + 2 * samples.size()); out += "WAVEfmt "; u32(16); u16(1); u16(1); u32(8000); u32(16000); u16(2); u16(16);
    out += "data"; u32(2 * samples.size());
    for (float s : samples) u16(static_cast<uint16_t>(static_cast<int16_t>(s * 32767)));
    return out;
  }
};

std::string run(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  pclose(p);
  return out;
}

}  // namespace

TEST_CASE("render: base64") {
  CHECK(base64_encode("") == "");
  CHECK(base64_encode("f") == "Zg==");
  CHECK(base64_encode("fo") == "Zm8=");
  CHECK(base64_encode("foo") == "Zm9v");
  CHECK(base64_encode("foobar") == "Zm9vYmFy");
}

TEST_CASE("render: the SVG timeline is well-formed and shows every beat and phrase") {
  Song s;
  TimelineInput in;
  in.envelope = peak_envelope(s.samples, 80);
  in.envelope_hop = 0.01;
  in.fragments = {3.0};
  const std::string svg = render_timeline_svg(s.c, s.lib, in);
  const std::string dir = m2d_test::temp_dir("svg");
  write_file_atomic(dir + "/t.svg", svg);
  const std::string counts = run(std::string(M2D_PYTHON) + " -c \"import sys,xml.etree.ElementTree as E; r=E.parse('" + dir +
                                 "/t.svg').getroot(); n='{http://www.w3.org/2000/svg}'; "
                                 "g={x.get('class'):x for x in r.iter(n+'g')}; "
                                 "print(len(list(g['beats'])), len(list(g['phrases'].iter(n+'rect'))), len(list(r.iter(n+'polygon'))))\"");
  CHECK(counts == "10 4 1\n");  // 10 beats; 2 phrases x (box + dance); the waveform
  CHECK(svg.find("song &lt;&amp;&gt;") != std::string::npos);
}

TEST_CASE("render: the HTML viewer renders and plays in headless Chromium") {
  if (std::system("command -v chromium >/dev/null 2>&1") != 0) {
    MESSAGE("skipped: chromium not installed (scripts/install-deps.sh installs it)");
    return;
  }
  Song s;
  const std::string dir = m2d_test::temp_dir("html");
  write_file_atomic(dir + "/song.wav", s.wav());
  ViewerInput in;
  in.audio_path = dir + "/song.wav";
  const std::string html = render_viewer_html(s.c, s.lib, s.motion, in);
  CHECK(html.find("data:audio/wav;base64,") != std::string::npos);
  write_file_atomic(dir + "/v.html", html);
  // Virtual time runs the page's clock ahead without waiting for it.
  const std::string dom = run("timeout 60 chromium --headless --no-sandbox --disable-gpu --mute-audio "
                              "--autoplay-policy=no-user-gesture-required --virtual-time-budget=5000 "
                              "--user-data-dir=" + dir + "/profile --dump-dom file://" + dir + "/v.html 2>/dev/null");
  REQUIRE(!dom.empty());
  std::smatch m;
  REQUIRE(std::regex_search(dom, m, std::regex("data-frames-drawn=\"(\\d+)\"")));
  CHECK(std::stoi(m[1]) > 5);
  CHECK(dom.find("data-playing=\"true\"") != std::string::npos);
  REQUIRE(std::regex_search(dom, m, std::regex("data-time=\"([0-9.]+)\"")));
  CHECK(std::stod(m[1]) > 0);  // the clock moved: it plays (how far depends on the machine's load)
  CHECK(std::regex_search(dom, std::regex("class=\"phrase current\" id=\"phrase-[01]\"")));
  CHECK(dom.find("class=\"alt chosen\"") != std::string::npos);
  CHECK(dom.find("frame ") != std::string::npos);
}
