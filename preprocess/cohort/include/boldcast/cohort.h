// `boldcast bids BIDS_DIR OUTPUT_DIR participant|group`: prep over every selected run of a
// BIDS dataset (raw, or fMRIPrep's derivatives of it), writing a BIDS-Derivatives dataset
// with one record per run, resumable, a bad run failing alone (docs/bids-app.md).
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "boldcast/bids.h"
#include "boldcast/error.h"
#include "boldcast/json.h"
#include "boldcast/nifti.h"
#include "boldcast/prep.h"
#include "boldcast/report.h"

namespace boldcast {

// A problem with the arguments or the dataset as a whole (exit code 2): nothing ran.
class BidsAppError : public Error {
public:
    explicit BidsAppError(const std::string& message) : Error(message) {}
};

struct BidsAppOptions {
    std::string bidsDir, outputDir, level;  // level: participant | group
    std::string derivatives;                // fMRIPrep's output folder; "" = the raw runs
    std::string space = "MNI152NLin2009cAsym";
    std::vector<std::string> participants, tasks, sessions, runs;  // filters (participants with or without "sub-")
    bool skipValidation = false;
    // The prep options of every run; func, structural, events, mask, confounds, the outputs,
    // tr and commandLine are set per run.
    PrepOptions prep;
    int threads = 0;  // 0: all cores
    bool noVdb = false, noReports = false, plan = false;
    std::string commandLine;  // recorded in dataset_description.json
};

// Runs the app. Returns 0 (every selected run ran or was up to date) or 1 (some run
// failed; its record says why and stderr lists it); throws BidsAppError for exit code 2.
// Progress and "up to date" lines go to `out`, warnings and failures to `err`.
int runBidsApp(const BidsAppOptions& options, std::ostream& out, std::ostream& err);

// prep's predicted peak resident memory for a run (bytes), from its functional and
// structural headers (structural null: none) and whether a .vdb is written.
uint64_t predictPrepPeakBytes(const NiftiHeader& func, const NiftiHeader* structural, bool vdb);

// The threads to give a run's job on a machine with `cores` cores.
int prepThreadsFor(uint64_t voxelVolumes, int cores);

// FNV-1a (64 bits) as 16 hex digits: the resume key over a canonical description.
std::string hashText(const std::string& text);

}  // namespace boldcast
