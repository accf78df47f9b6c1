// The stage profile: stages kept in first-use order and summed, a null profile costs nothing,
// the table names every stage, and songs side by side may share one profile.
#include <doctest/doctest.h>

#include <thread>
#include <vector>

#include "common/profile.h"

TEST_CASE("profile: stages sum in first-use order; a scope with no profile records nothing") {
  m2d::Profile p;
  p.add("decode", 0.5, 0.25);
  p.add("graph", 1.0, 2.0);
  p.add("decode", 0.25, 0.25);
  { m2d::Profile::Scope none(nullptr, "ignored"); }
  {
    m2d::Profile::Scope s(&p, "outputs");
    s.stop();
    s.stop();  // a second stop adds nothing
  }
  const std::vector<m2d::Profile::Stage> st = p.stages();
  REQUIRE(st.size() == 3);
  CHECK(st[0].name == "decode");
  CHECK(st[0].calls == 2);
  CHECK(st[0].wall == doctest::Approx(0.75));
  CHECK(st[0].cpu == doctest::Approx(0.5));
  CHECK(st[1].name == "graph");
  CHECK(st[2].name == "outputs");
  CHECK(st[2].calls == 1);
  CHECK(st[2].wall >= 0);
  const std::string t = p.table(2.0);
  for (const char* want : {"stage", "decode", "graph", "outputs", "sum of stages", "job wall"}) {
    CAPTURE(want);
    CHECK(t.find(want) != std::string::npos);
  }
  CHECK(t.find("ignored") == std::string::npos);
  CHECK(t.find("2.00") != std::string::npos);  // graph: CPU / wall = 2
}

TEST_CASE("profile: threads adding at once lose nothing") {
  m2d::Profile p;
  std::vector<std::thread> ts;
  for (int t = 0; t < 4; ++t)
    ts.emplace_back([&] {
      for (int i = 0; i < 1000; ++i) p.add(i % 2 ? "melody" : "structure", 0.001, 0.001);
    });
  for (std::thread& t : ts) t.join();
  const std::vector<m2d::Profile::Stage> st = p.stages();
  REQUIRE(st.size() == 2);
  CHECK(st[0].calls + st[1].calls == 4000);
  CHECK(st[0].calls == 2000);
}
