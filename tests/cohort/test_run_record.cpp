// The run record survives a round trip through JSON, and a broken one is named.
#include <catch2/catch.hpp>

#include "boldcast/error.h"
#include "boldcast/report.h"

using namespace boldcast;

TEST_CASE("run record: JSON round trip keeps every field") {
    RunRecord r;
    r.id = "sub-01_ses-2_task-motor_run-1";
    r.entities = {{"sub", "01"}, {"ses", "2"}, {"task", "motor"}, {"run", "1"}};
    r.bold = "/data/sub-01/ses-2/func/sub-01_ses-2_task-motor_run-1_bold.nii.gz";
    r.inputs.set("events", Json());
    r.bcv = "sub-01/ses-2/func/x.bcv";
    r.ok = true;
    r.prepSummary = Json::object();
    r.prepSummary.set("seconds", 1.5);
    r.options.set("fwhm_mm", 5.0);
    r.warnings = {"a", "b"};
    r.inputsHash = "abc123";
    const RunRecord back = RunRecord::fromJson(Json::parse(r.toJson().dump()), "rec.json");
    CHECK(back.toJson() == r.toJson());
    CHECK(back.entities.at("ses") == "2");
    CHECK(back.warnings == std::vector<std::string>{"a", "b"});
    CHECK(back.prepSummary["seconds"].asNumber() == 1.5);
}

TEST_CASE("run record: a missing or mistyped field is an error naming the file and the field") {
    RunRecord r;
    r.id = "sub-01_task-motor";
    Json j = r.toJson();
    j.set("ok", "yes");
    try {
        RunRecord::fromJson(j, "logs/sub-01_task-motor.json");
        FAIL("accepted ok = \"yes\"");
    } catch (const FormatError& e) {
        CHECK(e.file() == "logs/sub-01_task-motor.json");
        CHECK(e.field() == "ok");
    }
    CHECK_THROWS_AS(RunRecord::fromJson(Json::parse("{\"id\": \"x\"}"), "r.json"), FormatError);
    CHECK_THROWS_AS(RunRecord::fromJson(Json::parse("[]"), "r.json"), FormatError);
}
