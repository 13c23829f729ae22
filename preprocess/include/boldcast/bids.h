// A BIDS dataset as `boldcast bids` reads it: file names parsed into entities, the
// functional runs, the JSON sidecar inheritance principle, and which events table and
// structural belong to a run; and an fMRIPrep derivatives tree over it (docs/bids-app.md).
//
// Everything here is read-only and throws boldcast::FormatError naming the file and the
// entity (or field) at fault; which problem stops what is the caller's choice.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "boldcast/json.h"

namespace boldcast {

// The spec's entities in the order file names must give them (BIDS 1.9, appendix
// "Entity table"); a name with another key, or these out of order, is rejected.
const std::vector<std::string>& bidsEntityOrder();

// sub-01_ses-1_task-motor_run-1_bold.nii.gz -> entities {sub 01, ses 1, task motor, run 1},
// suffix "bold", extension ".nii.gz".
struct BidsName {
    std::vector<std::pair<std::string, std::string>> entities;  // in the name's order
    std::string suffix;
    std::string extension;  // from the first '.', lower case: ".nii.gz", ".json", ".tsv"

    bool has(const std::string& key) const;
    std::string get(const std::string& key) const;  // "" when absent
    // A copy with `key` set to `value` (inserted at its place in the spec's order), or
    // removed when `value` is empty.
    BidsName with(const std::string& key, const std::string& value) const;
    std::string stem() const;      // the entities as in the name: "sub-01_task-motor_run-1"
    std::string filename() const;  // stem + "_" + suffix + extension
};

// Throws FormatError(name, "entity", part, why) for a name the spec does not allow:
// no suffix, an empty or non-alphanumeric label, an unknown or repeated key, keys out of
// the spec's order, a run or echo index that is not a number.
BidsName parseBidsName(const std::string& filename);

// Entities of `subset` all present in `full` with the same values.
bool entitiesSubset(const BidsName& subset, const BidsName& full);

// One file of a dataset.
struct BidsFile {
    std::string path;  // as found under the root (root + relative path)
    BidsName name;
};

// One functional run: its file, or why its name could not be read (the run then
// fails alone; `subject` comes from its folder).
struct BidsRun {
    std::string path;
    std::string subject, session;  // labels, without "sub-" / "ses-"
    BidsName name;
    std::string nameError;  // non-empty: the name did not parse
};

// The sidecars that apply to a file, merged (the inheritance principle), with the files
// used in merge order and what was noticed on the way.
struct BidsMetadata {
    Json merged = Json::object();
    std::vector<std::string> sources;   // least specific first
    std::vector<std::string> warnings;
};

// The structural chosen for a run, with a warning when it came from another session.
struct BidsStructural {
    std::string path;
    std::vector<std::string> warnings;
};

class BidsLayout {
public:
    // Indexes the root's top-level files and everything under sub-*/ (derivatives/,
    // sourcedata/, code/ and hidden folders are not the raw dataset). `requireDescription`:
    // throws when there is no dataset_description.json (a raw dataset must have one).
    BidsLayout(const std::string& root, bool requireDescription = true);

    const std::string& root() const { return root_; }
    const std::vector<BidsFile>& files() const { return files_; }

    // sub-*/[ses-*/]func/*_bold.nii[.gz], sorted by path.
    std::vector<BidsRun> boldRuns() const;

    // Every `suffix` .json that applies to `target`: entities a subset of the target's,
    // in the target's folder or one above it up to the root. Merged from the top level
    // down (and, within one level, fewer entities first), later files overriding per key.
    // Two applicable files at one level with as many entities: an error naming both.
    // A malformed sidecar: an error naming it, with the parser's byte offset.
    BidsMetadata metadata(const std::string& target, const BidsName& name) const;

    // The events table of a run by the same rule (a top-level task-X_events.tsv applies to
    // every run of task X); the most specific one wins. "" when there is none.
    std::string events(const std::string& boldPath, const BidsName& bold) const;

    // The files in `folder` (relative to the root: "sub-01/anat") of `suffix` and a NIfTI
    // extension whose entities include all of `required`'s and none of `absent`; by path.
    std::vector<BidsFile> niftiIn(const std::string& folder, const std::string& suffix, const BidsName& required,
                                  const std::vector<std::string>& absent = {}) const;

    // The run's structural: a `suffix` (T1w) NIfTI whose entities include `required`'s (the
    // subject's, plus desc/space for derivatives) and none of `absent`, from the run's
    // session's anat/, else the subject's sessionless anat/, else another session's (with a
    // warning naming it). Several in one folder: the first by name, with a warning. None:
    // throws naming the run and the folders looked in.
    BidsStructural structural(const BidsRun& run, const std::string& suffix, const BidsName& required,
                              const std::vector<std::string>& absent = {}) const;

private:
    std::string root_;
    std::vector<BidsFile> files_;  // every parsed file (relative folders kept in path)
    std::vector<std::string> folders_;  // relative folder of each file, parallel to files_
};

// The fMRIPrep outputs of one run in one space (mask and confounds "" when absent).
struct FmriprepRun {
    std::string bold, mask, t1w, confounds;
    BidsMetadata metadata;  // the derivative bold's own sidecars (they override the raw run's)
    std::vector<std::string> warnings;
};

// An fMRIPrep derivatives tree (its own sub-*/ layout; dataset_description.json optional).
class FmriprepLayout {
public:
    explicit FmriprepLayout(const std::string& root);
    const std::string& root() const { return layout_.root(); }

    // Every space any desc-preproc_bold has ("T1w" for space-T1w), sorted.
    std::vector<std::string> spaces() const;

    // The run's files in `space` ("MNI152NLin2009cAsym", "T1w", or "S:res-R" to pick one
    // resolution). Throws FormatError naming the run, the space and the spaces found for the
    // run when it has no desc-preproc_bold there (or several resolutions and none chosen),
    // and when the preprocessed T1w of that space is missing. Without the bold's brain mask
    // prep makes its own (a warning); the confounds table is optional ("").
    FmriprepRun find(const BidsRun& run, const std::string& space) const;

private:
    BidsLayout layout_;
};

}  // namespace boldcast
