// `boldcast bids` end to end: the executable over tiny datasets, as a user runs it.
#include <sys/stat.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <thread>

#include "bids_fixture.h"
#include "boldcast/cohort.h"
#include "boldcast/confounds.h"
#include "boldcast/json.h"
#include "boldcast/report.h"
#include "boldcast/simulate.h"
#include "boldcast/version.h"
#include "run_command.h"
#include "test_paths.h"

using namespace boldcast;
using test::readText;
using test::writeText;
namespace fs = std::filesystem;

namespace {

test::CommandResult bids(const std::vector<std::string>& args, const std::string& scratch, const std::string& env = "") {
    std::vector<std::string> a = {"bids"};
    a.insert(a.end(), args.begin(), args.end());
    return test::runCommand(BOLDCAST_EXE, a, scratch, env);
}

Json jsonFile(const std::string& path) { return Json::parse(readText(path), path); }

RunRecord recordAt(const std::string& path) { return RunRecord::fromJson(jsonFile(path), path); }

// Sets a file's modification time ahead by `seconds` (touching an input).
void touchLater(const std::string& path, int seconds) {
    const auto t = fs::last_write_time(path);
    fs::last_write_time(path, t + std::chrono::seconds(seconds));
}

}  // namespace

TEST_CASE("bids app: outputs, their names and dataset_description.json", "[bids-app]") {
    const std::string dir = test::scratchDir("bids-app-outputs");
    const std::string root = dir + "/bids", out = dir + "/out";
    test::writeTinyDataset(root, {"01", "02"});
    // Session layout for 02's second run, with its own T1w and a SliceTiming.
    test::writeTinyBold(root + "/sub-03/ses-1/func/sub-03_ses-1_task-motor_run-1_bold.nii.gz");
    test::writeTinyT1w(root + "/sub-03/ses-1/anat/sub-03_ses-1_T1w.nii.gz");
    writeText(root + "/sub-03/ses-1/func/sub-03_ses-1_task-motor_run-1_bold.json",
              R"({"SliceTiming": [0, 1.0, 0.25, 1.25, 0.5, 1.5, 0.75, 1.75]})");
    const auto r = bids({root, out, "participant", "--skip-bids-validation", "--no-reports", "--fwhm", "4"}, dir);
    INFO(r.out << r.err);
    REQUIRE(r.code == 0);
    const std::vector<std::string> ids = {"sub-01_task-motor", "sub-02_task-motor", "sub-03_ses-1_task-motor_run-1"};
    for (const std::string& id : ids) CHECK(r.out.find(id + ": done") != std::string::npos);

    const Json d = jsonFile(out + "/dataset_description.json");
    CHECK(d["Name"].asString() == "boldcast");
    CHECK(d["DatasetType"].asString() == "derivative");
    CHECK(d["BIDSVersion"].asString() == "1.9.0");
    CHECK(d["GeneratedBy"][0]["Name"].asString() == "boldcast");
    CHECK(d["GeneratedBy"][0]["Version"].asString() == kVersion);
    CHECK(d["GeneratedBy"][0]["Description"].asString().find("bids " + root + " " + out + " participant") != std::string::npos);
    CHECK(d["SourceDatasets"][0]["URL"].asString() == "file://" + fs::weakly_canonical(root).string());
    CHECK(readText(out + "/.bidsignore").find("*.bcv") != std::string::npos);

    const std::string stem = out + "/sub-03/ses-1/func/sub-03_ses-1_task-motor_run-1_desc-activity_bold";
    for (const char* ext : {".nii.gz", ".json", ".bcv", ".vdb"}) CHECK(fs::is_regular_file(stem + ext));
    // Raw runs are realigned, their estimates written as fMRIPrep names its table, one row a volume.
    const ConfoundsTable motion = readConfoundsTsv(out + "/sub-03/ses-1/func/sub-03_ses-1_task-motor_run-1_desc-confounds_timeseries.tsv");
    CHECK(motion.rows == 40);
    CHECK(motion.find("framewise_displacement") != ConfoundsTable::npos);
    for (const char* s : {"01", "02"})
        CHECK(fs::is_regular_file(out + "/sub-" + s + "/func/sub-" + s + "_task-motor_desc-activity_bold.bcv"));
    const Json side = jsonFile(stem + ".json");
    CHECK(side["RepetitionTime"].asNumber() == 2.0);
    CHECK(side["TaskName"].asString() == "motor");
    CHECK(side["Units"].asString() == "z");
    CHECK(side["Mode"].asString() == "events");  // the top-level events table applies
    CHECK(side["Threshold"].isNumber());
    CHECK(side["ThresholdRule"].asString().find("|t| > 3.1") != std::string::npos);
    CHECK(side["PrepOptions"]["fwhm_mm"].asNumber() == 4.0);
    CHECK(side["PrepOptions"]["vdb"].asBool());
    CHECK(side["PrepOptions"]["realign"].asBool());
    CHECK(side["PrepOptions"]["coregister"].asBool());
    CHECK(side["SliceTiming"].size() == 8);
    CHECK_FALSE(side["SliceTimingCorrected"].asBool());
    CHECK(side["Sources"][0].asString() == "bids:raw:sub-03/ses-1/func/sub-03_ses-1_task-motor_run-1_bold.nii.gz");
    CHECK(side["Sources"][1].asString() == "bids:raw:sub-03/ses-1/anat/sub-03_ses-1_T1w.nii.gz");
    CHECK(side["Sources"][2].asString() == "bids:raw:task-motor_events.tsv");
    // 01 has no SliceTiming: no note.
    CHECK_FALSE(jsonFile(out + "/sub-01/func/sub-01_task-motor_desc-activity_bold.json").has("SliceTiming"));

    const NiftiHeader act = readNiftiHeader(stem + ".nii.gz");
    CHECK(act.dims[0] == 16);
    CHECK(act.timepoints() == 40);
    CHECK(act.datatype == DataType::Float32);

    const RunRecord rec = recordAt(out + "/logs/sub-03_ses-1_task-motor_run-1.json");
    CHECK(rec.ok);
    CHECK(rec.entities.at("sub") == "03");
    CHECK(rec.entities.at("ses") == "1");
    CHECK(rec.entities.at("run") == "1");
    CHECK(rec.bcv == "sub-03/ses-1/func/sub-03_ses-1_task-motor_run-1_desc-activity_bold.bcv");
    CHECK(rec.inputs["t1w"].asString() == root + "/sub-03/ses-1/anat/sub-03_ses-1_T1w.nii.gz");
    CHECK(rec.inputs["events"].asString() == root + "/task-motor_events.tsv");
    CHECK(rec.inputs["sidecars"].size() == 2);
    CHECK(rec.prepSummary["timesteps"].asInt() == 40);
    CHECK(rec.options["fwhm_mm"].asNumber() == 4.0);
}

TEST_CASE("bids app: a second run skips, touching an input or changing an option redoes", "[bids-app]") {
    const std::string dir = test::scratchDir("bids-app-resume");
    const std::string root = dir + "/bids", out = dir + "/out";
    test::writeTinyDataset(root, {"01", "02"});
    const std::vector<std::string> base = {root, out, "participant", "--skip-bids-validation", "--no-reports", "--no-vdb"};
    REQUIRE(bids(base, dir).code == 0);
    const std::string bcv1 = out + "/sub-01/func/sub-01_task-motor_desc-activity_bold.bcv";
    const auto t1 = fs::last_write_time(bcv1);

    auto again = bids(base, dir);
    REQUIRE(again.code == 0);
    CHECK(again.out.find("sub-01_task-motor: up to date") != std::string::npos);
    CHECK(again.out.find("sub-02_task-motor: up to date") != std::string::npos);
    CHECK(fs::last_write_time(bcv1) == t1);

    // An input of 01 (its T1w) changes: 01 is redone, 02 stays.
    touchLater(root + "/sub-01/anat/sub-01_T1w.nii.gz", 5);
    again = bids(base, dir);
    REQUIRE(again.code == 0);
    CHECK(again.out.find("sub-01_task-motor: done") != std::string::npos);
    CHECK(again.out.find("sub-02_task-motor: up to date") != std::string::npos);

    // A sidecar both inherit changes: both redone.
    touchLater(root + "/task-motor_bold.json", 10);
    again = bids(base, dir);
    CHECK(again.out.find("sub-01_task-motor: done") != std::string::npos);
    CHECK(again.out.find("sub-02_task-motor: done") != std::string::npos);

    // An option changes: redone; the same option again: up to date. --threads is not an option of the result.
    std::vector<std::string> changed = base;
    changed.insert(changed.end(), {"--fwhm", "3", "--threads", "1"});
    again = bids(changed, dir);
    CHECK(again.out.find("sub-01_task-motor: done") != std::string::npos);
    changed.back() = "2";
    again = bids(changed, dir);
    CHECK(again.out.find("sub-01_task-motor: up to date") != std::string::npos);

    // An output removed: redone.
    fs::remove(bcv1);
    again = bids(changed, dir);
    CHECK(again.out.find("sub-01_task-motor: done") != std::string::npos);
    CHECK(again.out.find("sub-02_task-motor: up to date") != std::string::npos);
    CHECK(fs::is_regular_file(bcv1));
}

TEST_CASE("bids app: a broken participant fails alone, with its record, and exit code 1", "[bids-app]") {
    const std::string dir = test::scratchDir("bids-app-broken");
    const std::string root = dir + "/bids", out = dir + "/out";
    test::writeTinyDataset(root, {"01", "02", "03", "04", "05"});
    // 02: a sidecar of its own without a RepetitionTime can still inherit it, so break it outright.
    writeText(root + "/sub-02/func/sub-02_task-motor_bold.json", R"({"RepetitionTime": "two"})");
    // 03: no T1w.
    fs::remove(root + "/sub-03/anat/sub-03_T1w.nii.gz");
    // 04: a broken NIfTI (truncated gzip).
    const std::string b4 = root + "/sub-04/func/sub-04_task-motor_bold.nii.gz";
    const std::string bytes = readText(b4);
    writeText(b4, bytes.substr(0, bytes.size() / 2));
    // 05: bad events.
    writeText(root + "/sub-05/func/sub-05_task-motor_events.tsv", "onset\tduration\n10\tlong\n");

    const auto r = bids({root, out, "participant", "--skip-bids-validation", "--no-reports", "--no-vdb"}, dir);
    INFO(r.out << r.err);
    CHECK(r.code == 1);
    CHECK(fs::is_regular_file(out + "/sub-01/func/sub-01_task-motor_desc-activity_bold.bcv"));
    CHECK(recordAt(out + "/logs/sub-01_task-motor.json").ok);
    struct Expect {
        std::string sub, inError;
    };
    for (const Expect& e : {Expect{"02", "RepetitionTime = \"two\""}, Expect{"03", "no T1w image"}, Expect{"04", b4},
                            Expect{"05", "sub-05_task-motor_events.tsv"}}) {
        INFO(e.sub);
        const RunRecord rec = recordAt(out + "/logs/sub-" + e.sub + "_task-motor.json");
        CHECK_FALSE(rec.ok);
        CHECK(rec.error.find(e.inError) != std::string::npos);
        CHECK(rec.bcv.empty());
        CHECK_FALSE(fs::exists(out + "/sub-" + e.sub + "/func/sub-" + e.sub + "_task-motor_desc-activity_bold.bcv"));
        // One line each on stderr: the run and its reason.
        CHECK(r.err.find("failed: sub-" + e.sub + "_task-motor: ") != std::string::npos);
    }
    CHECK(r.err.find("failed: sub-01") == std::string::npos);

    // Fixed, the failed run is redone (a failed record is never up to date) and the rest skipped.
    writeText(root + "/sub-02/func/sub-02_task-motor_bold.json", R"({"RepetitionTime": 2})");
    const auto again = bids({root, out, "participant", "--skip-bids-validation", "--no-reports", "--no-vdb", "--participant-label",
                             "01", "sub-02"}, dir);
    CHECK(again.code == 0);
    CHECK(again.out.find("sub-01_task-motor: up to date") != std::string::npos);
    CHECK(again.out.find("sub-02_task-motor: done") != std::string::npos);
}

TEST_CASE("bids app: dataset and usage errors exit 2 and name what is wrong", "[bids-app]") {
    const std::string dir = test::scratchDir("bids-app-usage");
    const std::string root = dir + "/bids";
    test::writeTinyDataset(root, {"01"});
    auto r = bids({root, dir + "/out", "subject", "--skip-bids-validation"}, dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("analysis level = subject") != std::string::npos);
    r = bids({root + "/sub-01", dir + "/out", "participant", "--skip-bids-validation"}, dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("dataset_description.json") != std::string::npos);
    r = bids({root, root + "/sub-01/out", "participant", "--skip-bids-validation"}, dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("a participant's folder") != std::string::npos);
    r = bids({root, dir + "/out", "participant", "--skip-bids-validation", "--participant-label", "07", "--task", "rest"}, dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("no run matched the filters (--participant-label 07 --task rest)") != std::string::npos);
    r = bids({root, dir + "/out", "participant", "--skip-bids-validation", "--confound-strategy", "motion6"}, dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("need --derivatives") != std::string::npos);
    r = bids({root, dir + "/out", "participant", "--skip-bids-validation", "--fwhm", "99"}, dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("--fwhm") != std::string::npos);
    r = bids({root, dir + "/out", "group"}, dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("no run records") != std::string::npos);
    CHECK_FALSE(fs::exists(dir + "/out/dataset_description.json"));

    // The validator: its errors stop everything (exit 2, its report on stderr); not found, a warning.
    writeText(dir + "/validator.sh", "#!/bin/sh\necho \"1: [ERR] Quick validation failed (code: 1 - NOT_INCLUDED) in $1\"\nexit 1\n");
    ::chmod((dir + "/validator.sh").c_str(), 0755);
    r = bids({root, dir + "/out", "participant", "--plan"}, dir, "BOLDCAST_BIDS_VALIDATOR=" + dir + "/validator.sh");
    CHECK(r.code == 2);
    CHECK(r.err.find("Quick validation failed (code: 1 - NOT_INCLUDED) in " + root) != std::string::npos);
    CHECK(r.err.find("--skip-bids-validation") != std::string::npos);
    writeText(dir + "/valid.sh", "#!/bin/sh\necho \"This dataset appears to be BIDS compatible.\"\nexit 0\n");
    ::chmod((dir + "/valid.sh").c_str(), 0755);
    r = bids({root, dir + "/out", "participant", "--plan"}, dir, "BOLDCAST_BIDS_VALIDATOR=" + dir + "/valid.sh");
    CHECK(r.code == 0);
    CHECK(r.err.empty());
    r = bids({root, dir + "/out", "participant", "--plan"}, dir, "BOLDCAST_BIDS_VALIDATOR=" + dir + "/missing.sh");
    CHECK(r.code == 2);
    CHECK(r.err.find("missing.sh: not an executable file") != std::string::npos);
    r = bids({root, dir + "/out", "participant", "--plan"}, dir, "BOLDCAST_BIDS_VALIDATOR= PATH=/nonexistent");
    CHECK(r.code == 0);
    CHECK(r.err.find("bids-validator is not on PATH") != std::string::npos);
}

TEST_CASE("bids app: filters select runs by participant, task, session and run", "[bids-app]") {
    const std::string dir = test::scratchDir("bids-app-filters");
    const std::string root = dir + "/bids";
    test::writeText(root + "/dataset_description.json", "{}");
    test::writeText(root + "/task-motor_bold.json", R"({"RepetitionTime": 2})");
    test::writeText(root + "/task-rest_bold.json", R"({"RepetitionTime": 2})");
    for (const char* s : {"01", "02"}) {
        test::writeTinyT1w(root + "/sub-" + s + "/anat/sub-" + s + "_T1w.nii.gz");
        for (const char* ses : {"1", "2"})
            for (const char* f : {"task-motor_run-01", "task-motor_run-02", "task-rest"})
                test::writeTinyBold(root + "/sub-" + s + "/ses-" + ses + "/func/sub-" + s + "_ses-" + ses + "_" + f + "_bold.nii.gz", 12);
    }
    auto ids = [&](std::vector<std::string> filters) {
        std::vector<std::string> args = {root, dir + "/out", "participant", "--skip-bids-validation", "--plan"};
        args.insert(args.end(), filters.begin(), filters.end());
        const auto r = bids(args, dir);
        INFO(r.err);
        REQUIRE(r.code == 0);
        std::vector<std::string> got;
        const Json plan = Json::parse(r.out);
        for (const Json& run : plan["runs"].items()) got.push_back(run["id"].asString());
        return got;
    };
    CHECK(ids({}).size() == 12);
    CHECK(ids({"--participant-label", "sub-02", "--session", "2", "--task", "rest"}) ==
          std::vector<std::string>{"sub-02_ses-2_task-rest"});
    CHECK(ids({"--participant-label", "01", "--run", "2", "--session", "ses-1", "2"}) ==
          std::vector<std::string>{"sub-01_ses-1_task-motor_run-02", "sub-01_ses-2_task-motor_run-02"});
    CHECK(ids({"--task", "motor", "--participant-label", "01", "02", "--session", "1"}).size() == 4);
    CHECK_FALSE(fs::exists(dir + "/out"));  // --plan writes nothing
}

TEST_CASE("bids app: fMRIPrep derivatives in a space, and a space that does not exist", "[bids-app]") {
    const std::string dir = test::scratchDir("bids-app-fmriprep");
    const std::string root = dir + "/bids", der = dir + "/fmriprep", out = dir + "/out";
    test::writeTinyDataset(root, {"01", "02"});
    for (const char* s : {"01", "02"}) {
        const std::string f = der + "/sub-" + s + "/func/sub-" + s + "_task-motor_";
        test::writeTinyBold(f + "space-MNI152NLin2009cAsym_desc-preproc_bold.nii.gz");
        test::writeTinyMask(f + "space-MNI152NLin2009cAsym_desc-brain_mask.nii.gz");
        writeText(f + "space-MNI152NLin2009cAsym_desc-preproc_bold.json",
                  R"({"RepetitionTime": 2.0, "SkullStripped": false, "SliceTimingCorrected": true})");
        writeText(f + "desc-confounds_timeseries.tsv", "trans_x\n0\n");
        test::writeTinyT1w(der + "/sub-" + s + "/anat/sub-" + s + "_space-MNI152NLin2009cAsym_desc-preproc_T1w.nii.gz");
    }
    writeText(root + "/sub-01/func/sub-01_task-motor_bold.json", R"({"SliceTiming": [0, 1, 0.25, 1.25, 0.5, 1.5, 0.75, 1.75]})");
    test::writeTinyBold(der + "/sub-01/func/sub-01_task-motor_space-T1w_desc-preproc_bold.nii.gz");
    test::writeTinyT1w(der + "/sub-01/anat/sub-01_desc-preproc_T1w.nii.gz");

    auto r = bids({root, out, "participant", "--skip-bids-validation", "--derivatives", der, "--space", "fsLR"}, dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("--space fsLR: no desc-preproc_bold in that space") != std::string::npos);
    CHECK(r.err.find("spaces found: MNI152NLin2009cAsym, T1w") != std::string::npos);

    r = bids({root, out, "participant", "--skip-bids-validation", "--derivatives", der, "--space", "MNI152NLin2009cAsym:2"}, dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("--space = MNI152NLin2009cAsym:2: expected SPACE or SPACE:res-LABEL") != std::string::npos);

    // T1w exists for 01 only: 02 fails alone, naming the spaces it has.
    r = bids({root, out, "participant", "--skip-bids-validation", "--derivatives", der, "--space", "T1w", "--no-reports", "--no-vdb"}, dir);
    INFO(r.out << r.err);
    CHECK(r.code == 1);
    CHECK(fs::is_regular_file(out + "/sub-01/func/sub-01_task-motor_space-T1w_desc-activity_bold.bcv"));
    const RunRecord bad = recordAt(out + "/logs/sub-02_task-motor_space-T1w.json");
    CHECK_FALSE(bad.ok);
    CHECK(bad.error.find("spaces found for it: MNI152NLin2009cAsym") != std::string::npos);

    r = bids({root, out, "participant", "--skip-bids-validation", "--derivatives", der, "--no-reports", "--no-vdb"}, dir);
    CHECK(r.code == 0);
    const std::string id = "sub-01_task-motor_space-MNI152NLin2009cAsym";
    const RunRecord rec = recordAt(out + "/logs/" + id + ".json");
    CHECK(rec.ok);
    CHECK(rec.entities.at("space") == "MNI152NLin2009cAsym");
    CHECK(rec.inputs["bold"].asString() == der + "/sub-01/func/sub-01_task-motor_space-MNI152NLin2009cAsym_desc-preproc_bold.nii.gz");
    CHECK(rec.inputs["mask"].asString() == der + "/sub-01/func/sub-01_task-motor_space-MNI152NLin2009cAsym_desc-brain_mask.nii.gz");
    CHECK(rec.inputs["t1w"].asString() == der + "/sub-01/anat/sub-01_space-MNI152NLin2009cAsym_desc-preproc_T1w.nii.gz");
    CHECK(rec.inputs["events"].asString() == root + "/task-motor_events.tsv");  // events from the raw dataset
    CHECK(rec.inputs["confounds"].isNull());  // available, not asked for
    bool noted = false;
    for (const std::string& w : rec.warnings) noted = noted || w.find("confounds available and unused") != std::string::npos;
    CHECK(noted);
    const Json side = jsonFile(out + "/sub-01/func/" + id + "_desc-activity_bold.json");
    CHECK(side["Sources"][0].asString() == "bids:fmriprep:sub-01/func/sub-01_task-motor_space-MNI152NLin2009cAsym_desc-preproc_bold.nii.gz");
    // The raw run's SliceTiming, corrected by fMRIPrep as its own sidecar says.
    CHECK(side["SliceTiming"].size() == 8);
    CHECK(side["SliceTimingCorrected"].asBool());
    // fMRIPrep's runs are realigned and in the structural's space already: neither step runs by default.
    CHECK_FALSE(side["PrepOptions"]["realign"].asBool());
    CHECK_FALSE(side["PrepOptions"]["coregister"].asBool());
    CHECK_FALSE(fs::exists(out + "/sub-01/func/" + id + "_desc-confounds_timeseries.tsv"));
    CHECK(rec.prepSummary["realign"].isNull());
    CHECK(rec.inputs["sidecars"].size() == 3);  // raw top level, raw run, the derivative's
    const Json d = jsonFile(out + "/dataset_description.json");
    CHECK(d["SourceDatasets"].size() == 2);
    CHECK(d["DatasetLinks"]["fmriprep"].asString() == "file://" + fs::weakly_canonical(der).string());
}

TEST_CASE("bids app: --plan lists each run's inputs, size, threads and memory", "[bids-app]") {
    const std::string dir = test::scratchDir("bids-app-plan");
    const std::string root = dir + "/bids";
    test::writeTinyDataset(root, {"01"});
    test::writeTinyBold(root + "/sub-02/func/sub-02_task-motor_bold.nii.gz");
    const auto r = bids({root, dir + "/out", "participant", "--skip-bids-validation", "--plan"}, dir);
    INFO(r.err);
    REQUIRE(r.code == 0);
    const Json plan = Json::parse(r.out);
    REQUIRE(plan["runs"].size() == 2);
    const Json& a = plan["runs"][0];
    CHECK(a["id"].asString() == "sub-01_task-motor");
    CHECK(a["entities"]["task"].asString() == "motor");
    CHECK(a["inputs"]["bold"].asString() == root + "/sub-01/func/sub-01_task-motor_bold.nii.gz");
    CHECK(a["inputs"]["t1w"].asString() == root + "/sub-01/anat/sub-01_T1w.nii.gz");
    CHECK(a["voxels"].asInt() == 16 * 16 * 8);
    CHECK(a["volumes"].asInt() == 40);
    CHECK(a["voxel_volumes"].asInt() == 16 * 16 * 8 * 40);
    CHECK(a["threads"].asInt() == 1);
    CHECK(a["mem_mb"].asInt() > 100);
    CHECK(a["error"].isNull());
    CHECK_FALSE(a["up_to_date"].asBool());
    CHECK(a["outputs"]["bcv"].asString() == "sub-01/func/sub-01_task-motor_desc-activity_bold.bcv");
    CHECK(a["select"].dump() == R"(["--participant-label","01","--task","motor"])");
    // 02 has no T1w: listed with its error.
    CHECK(plan["runs"][1]["error"].asString().find("no T1w image") != std::string::npos);
    CHECK_FALSE(fs::exists(dir + "/out"));
}

TEST_CASE("bids app: the memory prediction lies between prep's measured peak and twice it on a seed-size run", "[bids-app]") {
    const std::string dir = test::scratchDir("bids-app-memory");
    SimulateOptions so;
    so.threads = 2;
    writeSimulatedRun(simulateRun(so), dir + "/sim");
    const auto r = test::runCommand(BOLDCAST_EXE,
                                    {"prep", "--func", dir + "/sim/func.nii.gz", "--struct", dir + "/sim/struct.nii.gz", "--events",
                                     dir + "/sim/events.tsv", "-o", dir + "/run.bcv", "--vdb", dir + "/run.vdb", "--activity-nifti",
                                     dir + "/run.nii.gz", "--json", "--quiet"},
                                    dir);
    REQUIRE(r.code == 0);
    const double peak = Json::parse(r.out)["peak_rss_bytes"].asNumber();
    const NiftiHeader func = readNiftiHeader(dir + "/sim/func.nii.gz");
    const NiftiHeader structural = readNiftiHeader(dir + "/sim/struct.nii.gz");
    const double predicted = static_cast<double>(predictPrepPeakBytes(func, &structural, true));
    INFO("measured " << peak / 1048576 << " MiB, predicted " << predicted / 1048576 << " MiB");
    CHECK(predicted > peak);
    CHECK(predicted < 2 * peak);
    // The HCP-scale run (104x104x72 x 1200 int16, 260x311x260 structural) measured once, too
    // long for a test: .bcv only 2479 MiB (docs/PERFORMANCE-full.md); events mode with the .vdb
    // and the activity NIfTI, as the app runs it, 2785 MiB (docs/bids-app.md).
    const NiftiHeader hcp = makeHeader({104, 104, 72, 1200}, DataType::Int16);
    const NiftiHeader hcpStruct = makeHeader({260, 311, 260}, DataType::UInt8);
    for (const auto& [vdb, measuredMiB] : {std::pair<bool, double>{false, 2479.0}, {true, 2785.0}}) {
        const double hcpPredicted = static_cast<double>(predictPrepPeakBytes(hcp, &hcpStruct, vdb));
        INFO("HCP scale, vdb " << vdb << ": predicted " << hcpPredicted / 1048576 << " MiB");
        CHECK(hcpPredicted > measuredMiB * 1048576);
        CHECK(hcpPredicted < 2 * measuredMiB * 1048576);
    }
    CHECK(prepThreadsFor(64ull * 64 * 24 * 126, 16) == 1);
    CHECK(prepThreadsFor(104ull * 104 * 72 * 1200, 16) == 16);
}

TEST_CASE("bids app: RepetitionTime and SliceTiming are checked, each error naming the run and the field", "[bids-app]") {
    const std::string dir = test::scratchDir("bids-app-sidecars");
    const std::string root = dir + "/bids";
    test::writeTinyDataset(root, {"01", "02", "03", "04", "05"});
    fs::remove(root + "/task-motor_bold.json");  // each subject's own sidecar below
    writeText(root + "/sub-01/sub-01_task-motor_bold.json", R"({"TaskName": "motor"})");
    writeText(root + "/sub-02/sub-02_task-motor_bold.json", R"({"RepetitionTime": 2, "SliceTiming": [0, 0.5, 1]})");
    writeText(root + "/sub-03/sub-03_task-motor_bold.json",
              R"({"RepetitionTime": 2, "SliceTiming": [0, 0.25, 0.5, 0.75, 1, 1.25, 1.5, 2.0]})");
    writeText(root + "/sub-04/sub-04_task-motor_bold.json", R"({"RepetitionTime": 2.5, "TaskName": "motor"})");
    writeText(root + "/sub-05/sub-05_task-motor_bold.json", R"({"RepetitionTime": 2, "TaskName": "motor",})");
    const auto r = bids({root, dir + "/out", "participant", "--skip-bids-validation", "--plan"}, dir);
    INFO(r.err);
    REQUIRE(r.code == 0);
    const Json plan = Json::parse(r.out);
    REQUIRE(plan["runs"].size() == 5);
    const std::string b1 = root + "/sub-01/func/sub-01_task-motor_bold.nii.gz";
    CHECK(plan["runs"][0]["error"].asString().rfind(b1 + ": RepetitionTime: missing from the sidecars (merged from " + root +
                                                    "/sub-01/sub-01_task-motor_bold.json)", 0) == 0);
    CHECK(plan["runs"][1]["error"].asString().find("SliceTiming = 3 entries: expected one per slice (8, dim[3]") != std::string::npos);
    CHECK(plan["runs"][2]["error"].asString().find("SliceTiming[7] = 2: must be within [0, RepetitionTime = 2 s)") != std::string::npos);
    // A TR that disagrees with the header: the sidecar's is used, with a warning.
    CHECK(plan["runs"][3]["error"].isNull());
    CHECK(plan["runs"][3]["warnings"][0].asString().find("RepetitionTime 2.5 s in the sidecars, pixdim[4] 2 s") != std::string::npos);
    // A malformed sidecar names its file.
    CHECK(plan["runs"][4]["error"].asString().find(root + "/sub-05/sub-05_task-motor_bold.json") != std::string::npos);
}

TEST_CASE("bids app: group reads every record, names a broken one, and exits 1 when a run failed", "[bids-app]") {
    const std::string dir = test::scratchDir("bids-app-group");
    const std::string root = dir + "/bids", out = dir + "/out";
    test::writeTinyDataset(root, {"01", "02"});
    fs::remove(root + "/sub-02/anat/sub-02_T1w.nii.gz");
    const auto p = bids({root, out, "participant", "--skip-bids-validation", "--no-vdb"}, dir);
    REQUIRE(p.code == 1);
    writeText(out + "/logs/sub-09_task-motor.json", "{\"id\": ");
    auto g = bids({root, out, "group"}, dir);
    CHECK(g.code == 1);
    CHECK(g.err.find("skipping a broken run record: " + out + "/logs/sub-09_task-motor.json") != std::string::npos);
    CHECK(g.err.find("failed: sub-02_task-motor: ") != std::string::npos);
    // The failed participant fixed and redone: group exits 0.
    test::writeTinyT1w(root + "/sub-02/anat/sub-02_T1w.nii.gz");
    REQUIRE(bids({root, out, "participant", "--skip-bids-validation", "--no-vdb", "--participant-label", "02"}, dir).code == 0);
    fs::remove(out + "/logs/sub-09_task-motor.json");
    g = bids({root, out, "group"}, dir);
    CHECK(g.code == 0);
    CHECK(g.err.empty());
}
