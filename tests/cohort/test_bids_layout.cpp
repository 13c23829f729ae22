// The BIDS layout: names, the inheritance principle, the events and structural a run gets,
// and fMRIPrep's spaces.
#include <catch2/catch.hpp>

#include "bids_fixture.h"
#include "boldcast/bids.h"
#include "boldcast/error.h"
#include "test_paths.h"

using namespace boldcast;
using test::writeText;

namespace {

BidsRun runOf(const BidsLayout& layout, const std::string& filename) {
    for (const BidsRun& r : layout.boldRuns())
        if (std::filesystem::path(r.path).filename() == filename) return r;
    FAIL("no run " << filename);
    return {};
}

// An empty NIfTI-named file is enough for the layout (it reads names, not voxels).
void touch(const std::string& path) { writeText(path, ""); }

}  // namespace

TEST_CASE("bids names: entities, suffix and extension") {
    const BidsName n = parseBidsName("sub-01_ses-pre_task-motor_acq-fast_dir-AP_run-02_echo-1_bold.nii.gz");
    REQUIRE(n.entities.size() == 7);
    CHECK(n.get("sub") == "01");
    CHECK(n.get("ses") == "pre");
    CHECK(n.get("task") == "motor");
    CHECK(n.get("acq") == "fast");
    CHECK(n.get("dir") == "AP");
    CHECK(n.get("run") == "02");
    CHECK(n.get("echo") == "1");
    CHECK(n.suffix == "bold");
    CHECK(n.extension == ".nii.gz");
    CHECK(n.stem() == "sub-01_ses-pre_task-motor_acq-fast_dir-AP_run-02_echo-1");
    CHECK(n.filename() == "sub-01_ses-pre_task-motor_acq-fast_dir-AP_run-02_echo-1_bold.nii.gz");

    const BidsName d = parseBidsName("/x/sub-01_task-motor_space-MNI152NLin2009cAsym_res-2_desc-preproc_bold.nii.gz");
    CHECK(d.get("space") == "MNI152NLin2009cAsym");
    CHECK(d.get("res") == "2");
    CHECK(d.get("desc") == "preproc");
    // with() puts an entity at its place in the spec's order.
    CHECK(n.with("space", "T1w").with("desc", "activity").stem() ==
          "sub-01_ses-pre_task-motor_acq-fast_dir-AP_run-02_echo-1_space-T1w_desc-activity");
    CHECK(n.with("acq", "").stem() == "sub-01_ses-pre_task-motor_dir-AP_run-02_echo-1");
    const BidsName top = parseBidsName("task-motor_bold.json");
    CHECK(top.entities.size() == 1);
    CHECK(top.extension == ".json");
    CHECK(entitiesSubset(top, n));
    CHECK_FALSE(entitiesSubset(parseBidsName("task-rest_bold.json"), n));
}

TEST_CASE("bids names: a bad name is an error naming the file and the part") {
    const std::vector<std::pair<std::string, std::string>> bad = {
        {"sub-01_task-mo_tor_bold.nii.gz", "tor"},          // a part without key-label
        {"sub-01_task-motor_bold-x.nii.gz", "bold-x"},      // no suffix
        {"sub-01_task-_bold.nii.gz", "task-"},              // empty label
        {"sub-01_task-mo.tor_bold.nii", "task-mo"},  // the name ends at the first dot: no suffix
        {"sub-01_colour-red_bold.nii", "colour-red"},       // not an entity
        {"sub-01_run-1_run-2_bold.nii", "run-2"},           // repeated
        {"task-motor_sub-01_bold.nii", "sub-01"},           // out of order
        {"sub-01_task-motor_run-a_bold.nii", "run-a"},      // an index that is not a number
        {"sub-01_task-mo+tor_bold.nii", "task-mo+tor"},     // not alphanumeric
    };
    for (const auto& [name, part] : bad) {
        INFO(name);
        try {
            parseBidsName(name);
            FAIL("accepted " << name);
        } catch (const FormatError& e) {
            CHECK(e.file() == name);
            CHECK(e.value() == part);
        }
    }
}

TEST_CASE("bids layout: sidecars merge from the top level down, the more specific overriding") {
    const std::string root = test::scratchDir("bids-inherit");
    writeText(root + "/dataset_description.json", "{}");
    writeText(root + "/task-motor_bold.json", R"({"RepetitionTime": 2.0, "TaskName": "motor", "Top": 1, "Over": "top"})");
    writeText(root + "/task-rest_bold.json", R"({"RepetitionTime": 9.0})");
    writeText(root + "/sub-01/sub-01_task-motor_bold.json", R"({"Over": "subject", "Subject": true})");
    writeText(root + "/sub-01/ses-1/func/sub-01_ses-1_task-motor_run-1_bold.json", R"({"Over": "run", "RepetitionTime": 1.5})");
    // Not applicable: another run, another subject, another suffix.
    writeText(root + "/sub-01/ses-1/func/sub-01_ses-1_task-motor_run-2_bold.json", R"({"Over": "run 2"})");
    writeText(root + "/sub-02/sub-02_task-motor_bold.json", R"({"Over": "sub-02"})");
    writeText(root + "/task-motor_events.json", R"({"Over": "events"})");
    touch(root + "/sub-01/ses-1/func/sub-01_ses-1_task-motor_run-1_bold.nii.gz");
    touch(root + "/sub-01/ses-1/func/sub-01_ses-1_task-motor_run-2_bold.nii.gz");
    const BidsLayout layout(root);
    const BidsRun r1 = runOf(layout, "sub-01_ses-1_task-motor_run-1_bold.nii.gz");
    const BidsMetadata m = layout.metadata(r1.path, r1.name);
    REQUIRE(m.sources.size() == 3);
    CHECK(m.sources[0] == root + "/task-motor_bold.json");
    CHECK(m.sources[1] == root + "/sub-01/sub-01_task-motor_bold.json");
    CHECK(m.sources[2] == root + "/sub-01/ses-1/func/sub-01_ses-1_task-motor_run-1_bold.json");
    CHECK(m.merged["Over"].asString() == "run");
    CHECK(m.merged["RepetitionTime"].asNumber() == 1.5);
    CHECK(m.merged["Top"].asNumber() == 1);
    CHECK(m.merged["Subject"].asBool());
    CHECK(m.merged["TaskName"].asString() == "motor");
    const BidsRun r2 = runOf(layout, "sub-01_ses-1_task-motor_run-2_bold.nii.gz");
    const BidsMetadata m2 = layout.metadata(r2.path, r2.name);
    CHECK(m2.merged["Over"].asString() == "run 2");
    CHECK(m2.merged["RepetitionTime"].asNumber() == 2.0);

    SECTION("two sidecars at one level with as many entities: an error naming both") {
        writeText(root + "/sub-01/sub-01_run-1_bold.json", R"({"Over": "x"})");
        const BidsLayout l2(root);
        try {
            l2.metadata(r1.path, r1.name);
            FAIL("accepted two sidecars at one level");
        } catch (const FormatError& e) {
            CHECK(e.field() == "sidecar");
            CHECK(e.value().find("sub-01_task-motor_bold.json") != std::string::npos);
            CHECK(e.value().find("sub-01_run-1_bold.json") != std::string::npos);
        }
    }
    SECTION("a malformed sidecar: an error naming it and the byte offset") {
        writeText(root + "/sub-01/sub-01_task-motor_bold.json", "{\"Over\": \"subject\",}");
        const BidsLayout l2(root);
        try {
            l2.metadata(r1.path, r1.name);
            FAIL("accepted a malformed sidecar");
        } catch (const Error& e) {
            const std::string what = e.what();
            CHECK(what.find(root + "/sub-01/sub-01_task-motor_bold.json") != std::string::npos);
            CHECK(what.find("offset") != std::string::npos);
        }
    }
}

TEST_CASE("bids layout: events by inheritance, the T1w of the session, else sessionless, else another session") {
    const std::string root = test::scratchDir("bids-select");
    writeText(root + "/dataset_description.json", "{}");
    writeText(root + "/task-motor_events.tsv", test::kTinyEvents);
    writeText(root + "/sub-01/ses-2/func/sub-01_ses-2_task-motor_run-1_events.tsv", test::kTinyEvents);
    for (const char* f : {"sub-01/ses-1/func/sub-01_ses-1_task-motor_run-1_bold.nii.gz",
                          "sub-01/ses-2/func/sub-01_ses-2_task-motor_run-1_bold.nii.gz",
                          "sub-01/ses-3/func/sub-01_ses-3_task-rest_bold.nii.gz",
                          "sub-02/ses-1/func/sub-02_ses-1_task-motor_bold.nii.gz",
                          "sub-02/ses-2/func/sub-02_ses-2_task-motor_bold.nii.gz",
                          "sub-03/func/sub-03_task-motor_bold.nii.gz",
                          "sub-01/ses-2/anat/sub-01_ses-2_T1w.nii.gz", "sub-01/anat/sub-01_T1w.nii.gz",
                          "sub-02/ses-2/anat/sub-02_ses-2_acq-b_T1w.nii.gz", "sub-02/ses-2/anat/sub-02_ses-2_acq-a_T1w.nii"})
        touch(root + "/" + f);
    const BidsLayout layout(root);
    auto t1wOf = [&](const BidsRun& r) { return layout.structural(r, "T1w", BidsName{{{"sub", r.subject}}, "", ""}); };

    const BidsRun s1 = runOf(layout, "sub-01_ses-1_task-motor_run-1_bold.nii.gz");
    CHECK(layout.events(s1.path, s1.name) == root + "/task-motor_events.tsv");
    // No T1w in ses-1: the subject's sessionless one, without a warning.
    const BidsStructural a = t1wOf(s1);
    CHECK(a.path == root + "/sub-01/anat/sub-01_T1w.nii.gz");
    CHECK(a.warnings.empty());

    const BidsRun s2 = runOf(layout, "sub-01_ses-2_task-motor_run-1_bold.nii.gz");
    CHECK(layout.events(s2.path, s2.name) == root + "/sub-01/ses-2/func/sub-01_ses-2_task-motor_run-1_events.tsv");
    CHECK(t1wOf(s2).path == root + "/sub-01/ses-2/anat/sub-01_ses-2_T1w.nii.gz");

    const BidsRun rest = runOf(layout, "sub-01_ses-3_task-rest_bold.nii.gz");
    CHECK(layout.events(rest.path, rest.name).empty());

    // sub-02 ses-1 has no anat and no sessionless one: session 2's, with a warning naming it;
    // two there: the first by name, with a warning.
    const BidsRun b1 = runOf(layout, "sub-02_ses-1_task-motor_bold.nii.gz");
    const BidsStructural b = t1wOf(b1);
    CHECK(b.path == root + "/sub-02/ses-2/anat/sub-02_ses-2_acq-a_T1w.nii");
    REQUIRE(b.warnings.size() == 2);
    CHECK(b.warnings[0].find("several T1w") != std::string::npos);
    CHECK(b.warnings[1].find("session 2") != std::string::npos);
    CHECK(b.warnings[1].find("sub-02_ses-2_acq-a_T1w.nii") != std::string::npos);

    // sub-03 has none: an error naming the run and where it looked.
    const BidsRun c = runOf(layout, "sub-03_task-motor_bold.nii.gz");
    try {
        t1wOf(c);
        FAIL("found a T1w for sub-03");
    } catch (const FormatError& e) {
        CHECK(e.file() == c.path);
        CHECK(e.field() == "sub");
        CHECK(std::string(e.what()).find(root + "/sub-03/anat") != std::string::npos);
    }
}

TEST_CASE("bids layout: runs, and a run whose name does not parse or match its folder") {
    const std::string root = test::scratchDir("bids-runs");
    writeText(root + "/dataset_description.json", "{}");
    touch(root + "/sub-01/func/sub-01_task-motor_bold.nii.gz");
    touch(root + "/sub-01/func/sub-01_task-motor_bold.json");
    touch(root + "/sub-01/func/sub-02_task-motor_bold.nii");
    touch(root + "/sub-01/func/sub-01_task-mo_tor_bold.nii.gz");
    touch(root + "/sub-01/ses-1/func/sub-01_ses-1_task-motor_bold.nii.gz");
    touch(root + "/derivatives/x/sub-01/func/sub-01_task-motor_bold.nii.gz");
    const std::vector<BidsRun> runs = BidsLayout(root).boldRuns();
    REQUIRE(runs.size() == 4);
    CHECK(runs[0].path == root + "/sub-01/func/sub-01_task-mo_tor_bold.nii.gz");
    CHECK(runs[0].nameError.find("tor") != std::string::npos);
    CHECK(runs[1].nameError.empty());
    CHECK(runs[2].nameError.find("does not match its folder sub-01") != std::string::npos);
    CHECK(runs[3].session == "1");
    CHECK(runs[3].nameError.empty());
    CHECK_THROWS_AS(BidsLayout(root + "/sub-01"), FormatError);  // no dataset_description.json
}

TEST_CASE("fmriprep layout: the run's files in the chosen space, and a missing space names those found") {
    const std::string raw = test::scratchDir("bids-fmriprep-raw");
    const std::string der = test::scratchDir("bids-fmriprep");
    writeText(raw + "/dataset_description.json", "{}");
    touch(raw + "/sub-01/func/sub-01_task-motor_run-1_bold.nii.gz");
    touch(raw + "/sub-01/func/sub-01_task-motor_run-2_bold.nii.gz");
    const std::string f = der + "/sub-01/func/sub-01_task-motor_run-1_";
    for (const char* s : {"space-MNI152NLin2009cAsym_desc-preproc_bold.nii.gz", "space-MNI152NLin2009cAsym_desc-brain_mask.nii.gz",
                                 "space-T1w_desc-preproc_bold.nii.gz", "space-T1w_desc-brain_mask.nii.gz",
                                 "desc-confounds_timeseries.tsv"})
        touch(f + s);
    writeText(f + "space-T1w_desc-preproc_bold.json", R"({"RepetitionTime": 2.5, "SkullStripped": false})");
    touch(der + "/sub-01/func/sub-01_task-motor_run-2_space-T1w_desc-preproc_bold.nii.gz");
    touch(der + "/sub-01/anat/sub-01_desc-preproc_T1w.nii.gz");
    touch(der + "/sub-01/anat/sub-01_space-MNI152NLin2009cAsym_desc-preproc_T1w.nii.gz");
    const BidsLayout layout(raw);
    const FmriprepLayout fp(der);
    CHECK(fp.spaces() == std::vector<std::string>{"MNI152NLin2009cAsym", "T1w"});
    const BidsRun r1 = runOf(layout, "sub-01_task-motor_run-1_bold.nii.gz");

    const FmriprepRun mni = fp.find(r1, "MNI152NLin2009cAsym");
    CHECK(mni.bold == f + "space-MNI152NLin2009cAsym_desc-preproc_bold.nii.gz");
    CHECK(mni.mask == f + "space-MNI152NLin2009cAsym_desc-brain_mask.nii.gz");
    CHECK(mni.t1w == der + "/sub-01/anat/sub-01_space-MNI152NLin2009cAsym_desc-preproc_T1w.nii.gz");
    CHECK(mni.confounds == f + "desc-confounds_timeseries.tsv");
    CHECK(mni.metadata.sources.empty());

    const FmriprepRun t1 = fp.find(r1, "T1w");
    CHECK(t1.bold == f + "space-T1w_desc-preproc_bold.nii.gz");
    CHECK(t1.t1w == der + "/sub-01/anat/sub-01_desc-preproc_T1w.nii.gz");  // T1w space: no space entity
    CHECK(t1.metadata.merged["RepetitionTime"].asNumber() == 2.5);

    // run-2 has only T1w (and no mask: prep makes its own, with a warning).
    const BidsRun r2 = runOf(layout, "sub-01_task-motor_run-2_bold.nii.gz");
    const FmriprepRun r2t = fp.find(r2, "T1w");
    CHECK(r2t.mask.empty());
    CHECK(r2t.confounds.empty());
    REQUIRE(r2t.warnings.size() == 1);
    CHECK(r2t.warnings[0].find("prep makes its own") != std::string::npos);
    try {
        fp.find(r2, "MNI152NLin2009cAsym");
        FAIL("found a missing space");
    } catch (const FormatError& e) {
        CHECK(e.file() == r2.path);
        CHECK(e.field() == "space");
        CHECK(e.value() == "MNI152NLin2009cAsym");
        CHECK(std::string(e.what()).find("spaces found for it: T1w") != std::string::npos);
    }
    try {
        fp.find(r1, "fsLR");
        FAIL("found a missing space");
    } catch (const FormatError& e) {
        CHECK(std::string(e.what()).find("spaces found for it: MNI152NLin2009cAsym, T1w") != std::string::npos);
    }

    SECTION("two resolutions: an error until one is chosen") {
        touch(f + "space-MNI152NLin2009cAsym_res-2_desc-preproc_bold.nii.gz");
        const FmriprepLayout fp2(der);
        CHECK_THROWS_WITH(fp2.find(r1, "MNI152NLin2009cAsym"), Catch::Contains("res-LABEL"));
        CHECK(fp2.find(r1, "MNI152NLin2009cAsym:res-2").bold == f + "space-MNI152NLin2009cAsym_res-2_desc-preproc_bold.nii.gz");
        CHECK_THROWS_AS(fp2.find(r1, "MNI152NLin2009cAsym:2"), FormatError);
    }
}
