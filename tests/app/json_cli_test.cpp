// End-to-end: `--json` of every command that prints a result (docs/cli-json.md). Each command
// runs both ways on the real binary; the JSON must parse, carry its schema and agree with the
// plain output (which rounds, hence the relative tolerances).

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/file.h"
#include "rapid_process.h"
#include "store/store.h"
#include "tests/app/batch_trials_fixture.h"
#include "tests/temp_dir.h"

namespace {

using rapid::testing::ProcessResult;
using rapid::testing::reportValue;
using rapid::testing::runRapid;
using ::testing::HasSubstr;
using Json = nlohmann::json;

using rapid::testing::kFixtureTrial;
using rapid::testing::kSourceDir;
const std::string kTrials = (kSourceDir / "fixtures/trials").string();
using rapid::testing::kFixtureRig;

/// The first number after `label` in `text` (e.g. "J_B    = " -> 3.3699e-05); NaN if absent.
double numberAfter(const std::string& text, const std::string& label) {
  const auto at = text.find(label);
  if (at == std::string::npos) return std::nan("");
  std::istringstream in(text.substr(at + label.size()));
  double v = std::nan("");
  in >> v;
  return v;
}

/// |a - b| <= rel * |b|: the plain output prints 4 to 6 significant digits.
void expectClose(double json_value, double plain_value, double rel, const char* what) {
  EXPECT_NEAR(json_value, plain_value, rel * std::abs(plain_value)) << what;
}

Json parseDocument(const ProcessResult& r, const std::string& schema) {
  Json j;
  try {
    j = Json::parse(r.out);
  } catch (const Json::parse_error& e) {
    ADD_FAILURE() << "not JSON: " << e.what() << "\n" << r.out;
    return j;
  }
  EXPECT_EQ(j.value("schema", ""), schema);
  EXPECT_EQ(j.value("schema_version", 0), 1);
  return j;
}

class JsonCli : public ::testing::Test {
 protected:
  ProcessResult run(const std::vector<std::string>& args) { return runRapid(args, dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  rapid::testing::TempDir tmp_{"json-cli"};
  const std::filesystem::path& dir_ = tmp_.path();
};

TEST_F(JsonCli, IdentifyAgreesWithItsTable) {
  const auto plain = run({"identify", kFixtureTrial, "--rig", kFixtureRig});
  const auto json = run({"identify", kFixtureTrial, "--rig", kFixtureRig, "--json"});
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  ASSERT_EQ(json.exit_code, 0) << json.err;
  const Json j = parseDocument(json, "rapid-identify");
  EXPECT_EQ(j["source"], kFixtureTrial);
  expectClose(j["r_ohm"], reportValue(plain.out, "r"), 1e-4, "r");
  expectClose(j["k_nm_per_a"], reportValue(plain.out, "k"), 1e-4, "k");
  expectClose(j["js_kgm2"], reportValue(plain.out, "J_S"), 1e-4, "J_S");
  expectClose(j["b_nm_s"], reportValue(plain.out, "b"), 1e-4, "b");
  expectClose(j["cs_nm"], reportValue(plain.out, "c_S"), 1e-4, "c_S");
  expectClose(j["je_kgm2"], reportValue(plain.out, "J_E"), 1e-4, "J_E");
  expectClose(j["cm_nm"], reportValue(plain.out, "c_M"), 1e-4, "c_M");
  expectClose(j["condition_number"], numberAfter(plain.out, "condition number"), 1e-2, "cond");
  EXPECT_THAT(plain.out,
              HasSubstr("(method weighted, " + std::to_string(j["n_used"].get<int>()) + " of " +
                        std::to_string(j["n_total"].get<int>()) + " samples used)"));
}

TEST_F(JsonCli, RunAndReplayAgreeWithTheirSummaries) {
  const std::vector<std::string> sim{"run",     "--motor", "maxon-amax22-64", "--serial", "A22-009",
                                     "--bolts", "4",       "--duration",      "10"};
  auto plain_args = sim;
  plain_args.insert(plain_args.end(), {"--out", path("plain.csv")});
  auto json_args = sim;
  json_args.insert(json_args.end(), {"--out", path("json.csv"), "--json"});
  const auto plain = run(plain_args);
  const auto json = run(json_args);
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  ASSERT_EQ(json.exit_code, 0) << json.err;
  const Json j = parseDocument(json, "rapid-run");
  EXPECT_EQ(j["backend"], "sim");
  EXPECT_EQ(j["motor_serial"], "A22-009");
  EXPECT_EQ(j["disc_bolts"], 4);
  EXPECT_EQ(j["trial_file"], path("json.csv"));
  EXPECT_THAT(plain.out, HasSubstr(": " + std::to_string(j["rows"].get<int>()) + " rows"));
  EXPECT_TRUE(j["aborted"].is_null());
  EXPECT_TRUE(j["timing"].is_null());  // the sim runs unpaced
  const Json& id = j["identification"];
  ASSERT_TRUE(id.is_object());
  // Same seed, same bench: the same identification as the plain run's report.
  expectClose(id["r_ohm"], reportValue(plain.out, "r"), 1e-4, "r");
  expectClose(id["k_nm_per_a"], reportValue(plain.out, "k"), 1e-4, "k");
  expectClose(id["je_kgm2"], reportValue(plain.out, "J_E"), 1e-4, "J_E");

  const auto replay =
      run({"replay", path("json.csv"), "--out", path("replayed.csv"), "--no-identify", "--json"});
  ASSERT_EQ(replay.exit_code, 0) << replay.err;
  const Json jr = parseDocument(replay, "rapid-replay");
  EXPECT_EQ(jr["source"], path("json.csv"));
  EXPECT_EQ(jr["rows"], j["rows"]);
  EXPECT_TRUE(jr["identification"].is_null());  // --no-identify
}

TEST_F(JsonCli, AnAbortedRunPrintsItsSummaryAndExitsSix) {
  const auto r =
      run({"run", "--motor", "maxon-amax22-64", "--serial", "s", "--bolts", "4", "--duration", "5",
           "--max-current", "0.05", "--out", path("t.csv"), "--json"});
  EXPECT_EQ(r.exit_code, 6) << r.err;
  const Json j = parseDocument(r, "rapid-run");
  ASSERT_TRUE(j["aborted"].is_object());
  EXPECT_EQ(j["aborted"]["kind"], "limit");
  EXPECT_THAT(j["aborted"]["reason"].get<std::string>(), HasSubstr("current limit"));
  EXPECT_TRUE(j["identification"].is_null());
  EXPECT_THAT(r.err, HasSubstr("run ABORTED (limit)"));
  EXPECT_THAT(r.err,
              HasSubstr(std::to_string(j["rows"].get<int>()) + " rows saved to " + path("t.csv")));
}

TEST_F(JsonCli, RecoverAgreesWithItsLine) {
  const auto write = [&](const std::string& name) {
    std::ofstream(dir_ / name) << "# rapid-trial: 1\n# motor: M\n"
                               << "time_s,duty,supply_v,current_a,encoder_counts\n"
                               << "0,0,9,0,0\n0.01,0.1,9,0.01,1\n0.02,0.2,9";
  };
  write("a.csv.partial");
  write("b.csv.partial");
  const auto plain = run({"replay", "--recover", path("a.csv.partial")});
  const auto json = run({"replay", "--recover", path("b.csv.partial"), "--json"});
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  ASSERT_EQ(json.exit_code, 0) << json.err;
  const Json j = parseDocument(json, "rapid-replay-recover");
  EXPECT_EQ(j["trial_file"], path("b.csv"));
  EXPECT_EQ(j["rows"], 2);
  EXPECT_THAT(plain.out, HasSubstr("recovered 2 rows"));
  EXPECT_THAT(plain.out, HasSubstr("(marked aborted: " + j["aborted_reason"].get<std::string>()));
}

TEST_F(JsonCli, SpindownPrintsTheRigFileItsTableDescribes) {
  std::vector<std::string> args{"spindown"};
  for (const auto& e : std::filesystem::directory_iterator(kSourceDir / "fixtures/spindown")) {
    if (e.path().extension() == ".csv") args.push_back(e.path().string());
  }
  const auto plain = run(args);
  args.push_back("--json");
  const auto json = run(args);
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  ASSERT_EQ(json.exit_code, 0) << json.err;
  const Json j = parseDocument(json, "rapid-rig");  // the rig file's own schema
  expectClose(j["jb_kgm2"], numberAfter(plain.out, "J_B    = "), 1e-4, "J_B");
  expectClose(j["alpha_nm"], numberAfter(plain.out, "alpha  = "), 1e-4, "alpha");
  expectClose(j["beta_per_s2"], numberAfter(plain.out, "beta   = "), 1e-4, "beta");
  EXPECT_EQ(j["provenance"]["trials"].size(), args.size() - 2);
}

TEST_F(JsonCli, RigSubcommandsAgreeWithTheirText) {
  const auto params = run({"rig", "params"});
  const auto params_json = run({"rig", "params", "--json"});
  ASSERT_EQ(params_json.exit_code, 0) << params_json.err;
  const Json p = parseDocument(params_json, "rapid-rig-params");
  expectClose(p["jbolt_kgm2"], numberAfter(params.out, "J_Bolt"), 1e-5, "J_Bolt");
  expectClose(p["jnut_kgm2"], numberAfter(params.out, "J_Nut"), 1e-5, "J_Nut");

  const auto loads = run({"rig", "loads"});
  const auto loads_json = run({"rig", "loads", "--json"});
  ASSERT_EQ(loads_json.exit_code, 0) << loads_json.err;
  const Json l = parseDocument(loads_json, "rapid-rig-loads");
  EXPECT_THAT(loads.out, HasSubstr(std::to_string(l["count"].get<int>()) + " loads"));
  EXPECT_TRUE(l["jb_kgm2"].is_null());  // no --rig
  EXPECT_TRUE(l["loads"][0]["total_kgm2"].is_null());

  const auto rec = run({"rig", "recommend", "--torque-nm", "0.01"});
  const auto rec_json = run({"rig", "recommend", "--torque-nm", "0.01", "--json"});
  ASSERT_EQ(rec_json.exit_code, 0) << rec_json.err;
  const Json r = parseDocument(rec_json, "rapid-rig-recommend");
  EXPECT_THAT(rec.out, HasSubstr("recommended: " + std::to_string(r["bolts"].get<int>()) +
                                 " bolts, " + std::to_string(r["nuts"].get<int>()) + " nuts"));
  EXPECT_TRUE(r["note"].is_null());
}

TEST_F(JsonCli, DesignAndSimAgreeWithTheirText) {
  const auto design = run({"design", "mip"});
  const auto design_json = run({"design", "mip", "--json"});
  ASSERT_EQ(design_json.exit_code, 0) << design_json.err;
  const Json d = parseDocument(design_json, "rapid-design");
  expectClose(d["K"][0][0], numberAfter(design.out, "K =\n"), 1e-7, "K[0]");
  expectClose(d["stall_torque_nm"], numberAfter(design.out, "sigma = "), 1e-5, "sigma");

  // The scenario's own duration (5 s): a shorter run ends before the end condition held 1 s.
  const auto sim = run({"sim", "mip", "--out", path("a.csv")});
  const auto sim_json = run({"sim", "mip", "--out", path("b.csv"), "--json"});
  ASSERT_EQ(sim_json.exit_code, 0) << sim_json.err;
  const Json s = parseDocument(sim_json, "rapid-sim");
  EXPECT_EQ(s["trajectory_file"], path("b.csv"));
  EXPECT_TRUE(s["animation_file"].is_null());
  EXPECT_EQ(s["samples"], 501);
  EXPECT_EQ(s["reached"], true);
  expectClose(s["max_tilt_rad"].get<double>() * 180.0 / 3.14159265358979323846,
              numberAfter(sim.out, "max tilt "), 1e-3, "max tilt");
  expectClose(s["rms_duty"], numberAfter(sim.out, "rms duty "), 1e-3, "rms duty");
}

TEST_F(JsonCli, PlatformDesignAndSimAgreeWithTheirText) {
  const auto design = run({"design", "switchblade"});
  const auto design_json = run({"design", "switchblade", "--json"});
  ASSERT_EQ(design_json.exit_code, 0) << design_json.err;
  const Json d = parseDocument(design_json, "rapid-design");
  EXPECT_EQ(d["system"], "switchblade");
  ASSERT_FALSE(d["points"].empty());
  expectClose(d["points"][0]["K"][0][0], numberAfter(design.out, "K =\n"), 1e-7, "K[0][0]");
  // Vectors are arrays of numbers: one u* per row of K (the inputs).
  ASSERT_TRUE(d["points"][0]["u_star"].is_array());
  EXPECT_EQ(d["points"][0]["u_star"].size(), d["points"][0]["K"].size());
  EXPECT_TRUE(d["points"][0]["u_star"][0].is_number());
  EXPECT_TRUE(d["points"][0]["qr_star"][0].is_number());
  expectClose(d["points"][0]["max_abs_eigenvalue"], numberAfter(design.out, "max |z| = "), 1e-6,
              "max |z|");

  const auto sim = run({"sim", "switchbot", "--scenario", "stand"});
  const auto sim_json =
      run({"sim", "switchbot", "--scenario", "stand", "--json", "--out", path("s.csv")});
  ASSERT_EQ(sim.exit_code, 0) << sim.err;
  ASSERT_EQ(sim_json.exit_code, 0) << sim_json.err;
  const Json s = parseDocument(sim_json, "rapid-sim");
  // The key order of docs/cli-json.md, the platform said once (as `system`, like sim mip).
  std::size_t previous = 0;
  for (const char* key : {"\"schema_version\"", "\"system\"", "\"scenario\"", "\"trajectory_file\"",
                          "\"animation_file\"", "\"end_condition\""}) {
    const std::size_t at = sim_json.out.find(key);
    ASSERT_NE(at, std::string::npos) << key;
    EXPECT_GT(at, previous) << key;
    previous = at;
  }
  EXPECT_EQ(sim_json.out.find("\"platform\""), std::string::npos);
  EXPECT_EQ(s["system"], "switchbot");
  EXPECT_EQ(s["trajectory_file"], path("s.csv"));
  EXPECT_TRUE(s["reason"].is_null());
  // The text names the time in shortest form ("reached at 4.95 s", not "4.950000").
  EXPECT_THAT(sim.out, HasSubstr("reached at " + s["reached_at_s"].dump() + " s"));
  // "At rest" is the rates' RMS over the final stretch, printed to 3 digits beside its bound.
  expectClose(s["settling_rms"].get<double>(),
              numberAfter(sim.out, "largest rate RMS over the final 1.0 s = "), 5e-3,
              "settling RMS");
  EXPECT_EQ(s["settling_rms_below"].get<double>(), 0.05);
  ASSERT_FALSE(s["metrics"].empty());
  for (const auto& [name, value] : s["metrics"].get<std::map<std::string, double>>()) {
    expectClose(value, numberAfter(sim.out, "  " + name + " = "), 1e-5, name.c_str());
  }
  EXPECT_THAT(sim.out, HasSubstr(s["integrator_steps"].dump() + " integrator steps"));
}

TEST_F(JsonCli, DbShowPrintsBothKeysOfATrialStoredBeforeSchemaV9) {
  // tests/store/fixtures/rapid-v8.db (README there), migrated on open: its trial 2 (CRLF) keeps
  // the SHA-256 rapid 8 stored and has the XXH3-128 xxh128sum gives of the same file.
  std::filesystem::copy_file(kSourceDir / "tests/store/fixtures/rapid-v8.db", path("v8.db"));
  const auto show = run({"db", "show", "2", "--db", path("v8.db")});
  ASSERT_EQ(show.exit_code, 0) << show.err;
  EXPECT_NE(show.out.find("  xxh128 37f1089f1548b77788a812160e8dc520\n  sha256 "
                          "32a7f0f091af4496146b642dd00e380bb69b8ed428dd671df346e913b2ad61ea\n"),
            std::string::npos)
      << show.out;
  const Json t =
      parseDocument(run({"db", "show", "2", "--db", path("v8.db"), "--json"}), "rapid-db-trial");
  EXPECT_EQ(t["xxh128"], "37f1089f1548b77788a812160e8dc520");
  EXPECT_EQ(t["sha256"], "32a7f0f091af4496146b642dd00e380bb69b8ed428dd671df346e913b2ad61ea");
  const auto exported =
      run({"db", "export-trial", "2", "--out", path("b.csv"), "--db", path("v8.db")});
  ASSERT_EQ(exported.exit_code, 0) << exported.err;
  EXPECT_EQ(rapid::store::xxh128Hex(rapid::base::readFile(path("b.csv"))),
            "37f1089f1548b77788a812160e8dc520");
}

TEST_F(JsonCli, AnOldDatabaseIsSaidToBeUpgradedOnStderrOnce) {
  // The v9 migration reads every trial: minutes for a large database, so the command says why it
  // is slow before it starts; stdout stays the command's own (here the lot table).
  std::filesystem::copy_file(kSourceDir / "tests/store/fixtures/rapid-v8.db", path("v8.db"));
  const auto first = run({"db", "lots", "--db", path("v8.db")});
  ASSERT_EQ(first.exit_code, 0) << first.err;
  EXPECT_NE(first.err.find("rapid: upgrading the database " + path("v8.db") +
                           " from schema v8 to v9: each of its 4 stored trials is read once"),
            std::string::npos)
      << first.err;
  EXPECT_EQ(first.out.find("upgrading"), std::string::npos) << first.out;
  const auto second = run({"db", "lots", "--db", path("v8.db")});
  ASSERT_EQ(second.exit_code, 0) << second.err;
  EXPECT_EQ(second.err.find("upgrading"), std::string::npos) << second.err;
  EXPECT_EQ(second.out, first.out);
}

TEST_F(JsonCli, BatchDbAndExportAgreeWithTheirText) {
  const std::string db = path("rapid.db");
  const auto batch =
      run({"batch", kTrials, "--lot", "J", "--rig", kFixtureRig, "--db", db, "--json"});
  ASSERT_EQ(batch.exit_code, 0) << batch.err;
  const Json b = parseDocument(batch, "rapid-batch");
  EXPECT_EQ(b["lot"], "J");
  ASSERT_EQ(b["files"].size(), 3u);
  EXPECT_EQ(b["counts"]["stored"], 3);
  // Files in input order (the directory's, sorted), whatever order the workers finished in.
  EXPECT_EQ(b["files"][0]["file"], (kSourceDir / "fixtures/trials/amax22-sim-01.csv").string());
  EXPECT_EQ(b["files"][2]["file"], (kSourceDir / "fixtures/trials/amax22-sim-03.csv").string());
  EXPECT_TRUE(b["files"][0]["reason"].is_null());
  EXPECT_THAT(batch.err, HasSubstr("3 stored, 0 already stored"));
  ASSERT_TRUE(b["summary"].is_object());
  EXPECT_EQ(b["summary"]["motors"].size(), 3u);

  // The same lot again as CSV: the summary's numbers, row for row.
  const auto csv = run({"batch", kTrials, "--lot", "J", "--rig", kFixtureRig, "--db", db, "--csv"});
  ASSERT_EQ(csv.exit_code, 0) << csv.err;
  const Json& m0 = b["summary"]["motors"][0];
  const std::string row = "J," + m0["serial"].get<std::string>() + ",k_nm_per_a,";
  ASSERT_THAT(csv.out, HasSubstr(row));
  const std::string line = csv.out.substr(csv.out.find(row));
  std::istringstream fields(line);
  std::string field;
  for (int i = 0; i < 6; ++i) std::getline(fields, field, ',');  // lot..mean
  expectClose(m0["k_nm_per_a"]["mean"], std::stod(field), 1e-15, "lot mean k");

  for (const std::string action : {"motors", "trials", "results", "lots"}) {
    const auto plain = run({"db", action, "--db", db});
    const auto json = run({"db", action, "--db", db, "--json"});
    ASSERT_EQ(json.exit_code, 0) << json.err;
    const Json j = parseDocument(json, "rapid-db-" + action);
    // One table line per row, after the header.
    const auto lines =
        static_cast<std::size_t>(std::count(plain.out.begin(), plain.out.end(), '\n'));
    EXPECT_EQ(j[action].size() + 1, lines) << action << "\n" << plain.out;
  }
  const Json results = Json::parse(run({"db", "results", "--db", db, "--json"}).out)["results"];
  const Json& first = results[0];
  EXPECT_TRUE(first["je_kgm2"].is_number());
  EXPECT_TRUE(first["je_kgm2_se"].is_number());

  const std::string trial_id = std::to_string(first["trial_id"].get<int>());
  const auto show = run({"db", "show", trial_id, "--db", db});
  const auto show_json = run({"db", "show", trial_id, "--db", db, "--json"});
  ASSERT_EQ(show_json.exit_code, 0) << show_json.err;
  const Json t = parseDocument(show_json, "rapid-db-trial");
  ASSERT_EQ(t["identifications"].size(), 1u);
  expectClose(t["identifications"][0]["r_ohm"], numberAfter(show.out, "r    = "), 1e-5, "r");
  expectClose(t["identifications"][0]["je_kgm2"], numberAfter(show.out, "J_E  = "), 1e-5, "J_E");
  const auto result =
      run({"db", "show", "--result", std::to_string(first["id"].get<int>()), "--db", db, "--json"});
  const Json res = parseDocument(result, "rapid-db-result");
  EXPECT_DOUBLE_EQ(res["report"]["r_ohm"].get<double>(), first["r_ohm"].get<double>());

  const auto exported =
      run({"db", "export-trial", trial_id, "--out", path("t.csv"), "--db", db, "--json"});
  ASSERT_EQ(exported.exit_code, 0) << exported.err;
  const Json e = parseDocument(exported, "rapid-db-export-trial");
  EXPECT_EQ(e["bytes"].get<std::uintmax_t>(), std::filesystem::file_size(path("t.csv")));
  // The trial's key is what xxh128sum prints of the exported file (Xxh128Hex.IsWhatXxh128sum-
  // Prints), in the text and the JSON; a trial stored now has no SHA-256.
  const std::string key = rapid::store::xxh128Hex(rapid::base::readFile(path("t.csv")));
  EXPECT_EQ(t["xxh128"], key);
  EXPECT_TRUE(t["sha256"].is_null());
  EXPECT_NE(show.out.find("  xxh128 " + key + "\n"), std::string::npos) << show.out;
  EXPECT_EQ(show.out.find("sha256"), std::string::npos) << show.out;

  const std::string serial = first["motor_serial"];
  const auto plain_export =
      run({"export", serial, "--format", "json", "--out", path("m1.json"), "--db", db});
  const auto json_export =
      run({"export", serial, "--format", "header", "--out", path("m1.h"), "--db", db, "--json"});
  ASSERT_EQ(plain_export.exit_code, 0) << plain_export.err;
  ASSERT_EQ(json_export.exit_code, 0) << json_export.err;
  const Json x = parseDocument(json_export, "rapid-export");
  EXPECT_EQ(x["selection"], "motor '" + serial + "'");
  EXPECT_EQ(x["out_file"], path("m1.h"));
  EXPECT_EQ(x["serial"], serial);
  EXPECT_EQ(x["lot"], "J") << "the one lot the motor's trials are in (issue 17)";
  EXPECT_EQ(x["motor"]["schema"], "rapid-motor-params");
  expectClose(x["k_nm_per_a"], numberAfter(plain_export.err, "(k = "), 1e-3, "k");
  EXPECT_TRUE(std::filesystem::exists(path("m1.h")));
}

TEST_F(JsonCli, DevicesListsWhatItFinds) {
  const auto none = run({"devices", "--dev-dir", dir_.string(), "--json"});
  ASSERT_EQ(none.exit_code, 0) << none.err;
  const Json n = parseDocument(none, "rapid-devices");
  EXPECT_TRUE(n["devices"].empty());
  EXPECT_TRUE(n["channel_map"].is_null());
  ASSERT_TRUE(n["usb_devices"].is_array());
  EXPECT_TRUE(n["usb_devices"].empty());
  // A file that is not a comedi device: listed, with why it could not be opened.
  std::ofstream(dir_ / "comedi0") << "not a device";
  const auto plain = run({"devices", "--dev-dir", dir_.string()});
  const auto json = run({"devices", "--dev-dir", dir_.string(), "--json"});
  ASSERT_EQ(json.exit_code, 0) << json.err;
  const Json j = parseDocument(json, "rapid-devices");
#if !RAPID_WITH_COMEDI
  // Without libcomedi no board is looked at, and the document says so.
  EXPECT_FALSE(j["comedi_checked"].get<bool>());
  EXPECT_TRUE(j["devices"].empty());
  return;
#endif
  EXPECT_TRUE(j["comedi_checked"].get<bool>());
  ASSERT_EQ(j["devices"].size(), 1u);
  const Json& d = j["devices"][0];
  EXPECT_EQ(d["path"], (dir_ / "comedi0").string());
  ASSERT_TRUE(d["open_error"].is_string());
  EXPECT_TRUE(d["driver"].is_null());
  EXPECT_THAT(plain.out, HasSubstr("cannot open: " + d["open_error"].get<std::string>()));
}

}  // namespace
