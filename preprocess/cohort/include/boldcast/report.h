// Reports of a cohort run (`boldcast bids`): one self-contained HTML page per participant
// and the group's index.html + group.tsv, from the record each run leaves behind.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "boldcast/json.h"

namespace boldcast {

// What one run of `boldcast bids ... participant` leaves for the reports and for resuming:
// saved as JSON beside the outputs, read back by `group`.
struct RunRecord {
    std::string id;                              // the run's entities as in its file names: "sub-01_ses-1_task-motor_run-1"
    std::map<std::string, std::string> entities;  // sub, ses, task, acq, run, space (those the run has), without prefixes
    std::string bold;                            // the input functional run
    Json inputs = Json::object();                // every input file: bold, t1w, events, mask, confounds (null when absent)
    std::string bcv, vdb, activityNifti, sidecar;  // outputs (paths relative to the output folder), empty when failed
    bool ok = false;
    std::string error;                           // why it failed, naming the file and the entity
    Json prepSummary;                            // runPrep's summary (stages, seconds, peak memory, warnings, censoring)
    Json options = Json::object();               // every prep option the run used
    std::vector<std::string> warnings;           // the sidecar's and prep's
    std::string inputsHash;                      // of the inputs' sizes and times and the options: what resuming compares

    Json toJson() const;
    static RunRecord fromJson(const Json& j, const std::string& source);  // throws FormatError naming source and field
};

// OUTPUT/sub-XX.html: every run of the participant with its pictures (the annotated
// cut-away at the peak, the contact sheet over time), the activity time course at the
// peak voxel, the motion and censoring plot when confounds were used, the options and
// the warnings. Images are embedded, so the page works offline and alone.
void writeParticipantReport(const std::string& outputDir, const std::string& participant, const std::vector<RunRecord>& runs);

// OUTPUT/index.html (one row per run: picture, peak z, censored fraction, prep time,
// warnings, a link to the participant's page) and OUTPUT/group.tsv (the same columns).
void writeGroupReport(const std::string& outputDir, const std::vector<RunRecord>& runs);

}  // namespace boldcast
