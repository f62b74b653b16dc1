#pragma once
// The graph files as the other tools read them: ConceptGraphs' object list and relations (its loaders index these
// keys), 3DSSG's relationships.json (its loaders read scan, split, objects, relationships for every scan).
#include <catch2/catch.hpp>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "engine/io/image_io.h"

namespace splatrel::test {

inline void checkGraphFiles(const std::filesystem::path& dir, size_t objects, size_t relations) {
  using nlohmann::json;
  auto read = [&](const char* f) {
    INFO(f);
    REQUIRE(std::filesystem::exists(dir / f));
    return json::parse(splatrel::readFileBytes((dir / f).string()));
  };
  const json cgo = read("conceptgraphs_objects.json"), cgr = read("conceptgraphs_relations.json"), rel = read("relationships.json"),
             sg = read("scene_graph.json");
  REQUIRE(cgo.is_array());
  CHECK(cgo.size() == objects);
  for (const json& o : cgo) {
    CHECK(o.at("id").is_number_integer());
    CHECK(o.at("object_tag").is_string());
    CHECK(o.at("caption").is_string());
    REQUIRE(o.at("possible_tags").is_array());
    CHECK(o.at("possible_tags").size() >= 1);
    CHECK(o.at("possible_tags")[0] == o.at("object_tag"));
    REQUIRE(o.at("bbox_center").size() == 3);
    REQUIRE(o.at("bbox_extent").size() == 3);
    for (int k = 0; k < 3; ++k) CHECK(o.at("bbox_extent")[k].get<double>() >= 0.0);
  }
  REQUIRE(cgr.is_array());
  CHECK(cgr.size() == relations);
  for (const json& r : cgr) {
    for (const char* side : {"object1", "object2"}) {
      CHECK(r.at(side).at("id").is_number_integer());
      CHECK(r.at(side).at("object_tag").is_string());
      CHECK(r.at(side).at("bbox_center").size() == 3);
      CHECK(r.at(side).at("bbox_extent").size() == 3);
    }
    CHECK(r.at("object_relation").is_string());
    CHECK(r.at("reason").is_string());
  }
  REQUIRE(rel.at("scans").size() == 1);
  const json& scan = rel.at("scans")[0];
  CHECK(scan.at("scan").is_string());
  CHECK(scan.at("split").is_number_integer());
  CHECK(scan.at("objects").size() == objects);
  CHECK(scan.at("relationships").size() == relations);
  for (const json& r : scan.at("relationships")) {
    REQUIRE(r.size() == 4);
    CHECK(r[2].is_number_integer());
    CHECK(r[3].is_string());
  }
  // splatrel's own: the same objects and relations, with the same names on both sides.
  CHECK(sg.at("nodes").size() == objects);
  CHECK(sg.at("edges").size() == relations);
  for (const json& n : sg.at("nodes")) {
    CHECK(n.at("class") == n.at("object_tag"));
    CHECK(n.at("bbox_min").size() == 3);
    CHECK(n.at("bbox_max").size() == 3);
  }
}

}  // namespace splatrel::test
