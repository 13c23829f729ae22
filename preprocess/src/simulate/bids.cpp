// `boldcast simulate --bids DIR`: simulated runs as a raw BIDS dataset, their truth as a
// derivatives dataset beside it, and (--fmriprep) what fMRIPrep would have made of them.
//
// Metadata follow the inheritance principle: the task's sidecar at the top holds what every
// run shares; one participant's runs carry a sidecar of their own that only adds a field.
// The structural is loaded (and its masks derived) once when it is the same for every run
// (Colin27 or a given NIfTI), and its compressed file written once and copied.
#include <tbb/task_arena.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include "boldcast/atomic_file.h"
#include "boldcast/error.h"
#include "boldcast/simulate.h"
#include "simulate_internal.h"

namespace boldcast {

namespace {

namespace fs = std::filesystem;

constexpr const char* kBidsVersion = "1.8.0";
constexpr const char* kFmriprepName = "boldcast simulate (fMRIPrep layout)";
constexpr const char* kMniSpace = "MNI152NLin2009cAsym";

// n with leading zeros to `width` digits.
std::string padded(int n, int width) {
    std::string s = std::to_string(n);
    return std::string(static_cast<size_t>(std::max(0, width - static_cast<int>(s.size()))), '0') + s;
}

void makeDirectories(const std::string& dir) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec || !fs::is_directory(dir)) throw IoError(dir, "cannot create the directory: " + ec.message());
}

std::string readWhole(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "cannot open for reading");
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) throw IoError(path, "read failed");
    return bytes;
}

// `link` names the same file as `target`: a hard link (made under a temporary name, then
// renamed into place) where the filesystem allows one, else a copy.
void linkOrCopy(const std::string& target, const std::string& link) {
    const std::string tmp = link + ".tmp-link";
    std::error_code ec;
    fs::remove(tmp, ec);
    fs::create_hard_link(target, tmp, ec);
    if (!ec) {
        fs::rename(tmp, link, ec);
        if (!ec) return;
        fs::remove(tmp, ec);
    }
    AtomicFile::writeWhole(link, readWhole(target));
}

// Interleaved acquisition (even slices, then odd), times from the volume's start.
Json sliceTiming(int64_t slices, double tr) {
    std::vector<double> times(static_cast<size_t>(slices));
    int64_t rank = 0;
    for (int parity = 0; parity < 2; ++parity)
        for (int64_t s = parity; s < slices; s += 2)
            times[static_cast<size_t>(s)] = std::round(static_cast<double>(rank++) * tr / static_cast<double>(slices) * 1e6) / 1e6;
    return Json::arrayOf(times);
}


// The structural's brain mask on the grid of the run's structural image (its own grid, or
// the 0.7 mm one of the HCP size): the mask sampled trilinearly, kept where >= 0.5.
NiftiImage structuralBrainMask(const sim::Structural& s, const NiftiHeader& t1) {
    const sim::Dims d{t1.dims[0], t1.dims[1], t1.dims[2]};
    const Mat4 toSource = multiply(inverseAffine(s.affine), t1.bestAffine());
    std::vector<float> brain(s.brain.begin(), s.brain.end());
    std::vector<uint8_t> bytes(sim::voxelCount(d));
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j)
            for (int64_t i = 0; i < d[0]; ++i) {
                const Vec3 q = transformPoint(toSource, {static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)});
                double value, unused;
                sim::trilinear2(brain.data(), brain.data(), s.dims, q[0], q[1], q[2], value, unused);
                bytes[static_cast<size_t>(i + d[0] * (j + d[1] * k))] = value >= 0.5 ? 1 : 0;
            }
    NiftiHeader h = makeHeader({d[0], d[1], d[2]}, DataType::UInt8);
    setAffine(h, t1.bestAffine(), t1.sformCode > 0 ? t1.sformCode : 2, t1.sformCode > 0 ? t1.sformCode : 2);
    h.xyztUnits = 2;
    h.description = "boldcast simulate: brain mask";
    return NiftiImage(std::move(h), std::move(bytes));
}

// fMRIPrep's outputs are coregistered: with a coregistration offset they carry the true affine
// (the correction times the header's), where the raw run's header lies.
NiftiImage coregistered(const NiftiImage& image, const Mat4& correction) {
    NiftiHeader h = image.header;
    setAffine(h, multiply(correction, h.bestAffine()), h.sformCode, h.qformCode);
    return NiftiImage(std::move(h), std::vector<uint8_t>(image.bytes(), image.bytes() + image.byteCount()));
}

Json generatedBy(const std::string& name, const SimulateBidsOptions& o, const std::string& description) {
    Json g = Json::object();
    g.set("Name", name);
    if (!o.version.empty()) g.set("Version", o.version);
    g.set("Description", description);
    Json list = Json::array();
    list.push(g);
    return list;
}

// Writes through AtomicFile and records the path.
struct Writer {
    std::vector<std::string> paths;
    void text(const std::string& path, const std::string& content) {
        AtomicFile::writeWhole(path, content);
        paths.push_back(path);
    }
    void json(const std::string& path, const Json& j) { text(path, j.dump(2) + "\n"); }
    // Level 1 for the 4D runs: their noise barely compresses (16.2 MB against 15.8 at level
    // 6), and level 6 took half of a dataset's time.
    void nifti(const std::string& path, const NiftiImage& image) {
        NiftiWriteOptions options;
        if (image.header.timepoints() > 1) options.gzipLevel = 1;
        writeNifti(path, image, options);
        paths.push_back(path);
    }
    void copy(const std::string& from, const std::string& path) {
        AtomicFile::writeWhole(path, readWhole(from));
        paths.push_back(path);
    }
    void link(const std::string& from, const std::string& path) {
        linkOrCopy(from, path);
        paths.push_back(path);
    }
};

std::string readme(const SimulateBidsOptions& o) {
    const std::string n = std::to_string(o.subjects), k = std::to_string(o.sessions);
    return "# boldcast simulate: " + n + " simulated participant" + (o.subjects == 1 ? "" : "s") + "\n\n" +
           "This dataset was written by `boldcast simulate --bids`. Every run is a deterministic phantom: a T2*-weighted "
           "echo-planar series made from a T1-weighted head (Colin27 when installed, which lies in MNI space), with a block "
           "design of 30 s task and 30 s rest, activation of known extent in the left primary motor cortex and the right "
           "visual cortex, a deactivation in the posterior cingulate, white and spatially coloured noise and slow drift. "
           "Each participant (" + n + ") and session (" + k + " per participant) has its own random seed, derived from the "
           "dataset's, so the runs differ in their noise, drift and head motion but share the anatomy. The true activation of "
           "every run, and the parameters it was made with (the head motion included), are in derivatives/truth/; with "
           "--fmriprep, derivatives/fmriprep/ holds what fMRIPrep would give: the realigned runs in T1w and "
           "MNI152NLin2009cAsym space (which coincide here), brain masks and the confounds table.\n";
}

}  // namespace

uint64_t bidsRunSeed(uint64_t datasetSeed, int subject, int session) {
    return datasetSeed + 100ULL * static_cast<uint64_t>(subject - 1) + static_cast<uint64_t>(session - 1);
}

namespace {

std::vector<std::string> writeBids(const SimulateBidsOptions& o) {
    if (o.directory.empty()) throw Error("simulate: --bids: the directory is empty");
    if (o.subjects < 1 || o.subjects > 9999)
        throw FormatError("--subjects", "", std::to_string(o.subjects), "must be 1..9999");
    if (o.sessions < 1 || o.sessions > 99) throw FormatError("--sessions", "", std::to_string(o.sessions), "must be 1..99");
    if (o.task.empty() || !std::all_of(o.task.begin(), o.task.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) != 0; }))
        throw FormatError("--task", "", o.task, "a BIDS label is letters and digits only");

    const std::string root = o.directory.back() == '/' ? o.directory : o.directory + "/";
    makeDirectories(root);
    Writer w;
    const std::string task = "task-" + o.task;
    const int subWidth = std::max(2, static_cast<int>(std::to_string(o.subjects).size()));
    const bool sessions = o.sessions > 1;

    // Loaded once when every run shares it; the T1w compressed once per structural.
    std::unique_ptr<sim::Structural> shared;
    if (!sim::structuralDependsOnSeed(o.run)) shared = std::make_unique<sim::Structural>(sim::loadStructural(o.run));
    std::string sharedT1Path, sharedMaskPath;

    Json taskSidecar = Json::object();
    std::string participants = "participant_id\tgroup\n";
    const std::string truthRoot = root + "derivatives/truth/";
    const std::string prepRoot = root + "derivatives/fmriprep/";
    Json truthSidecar;

    for (int sub = 1; sub <= o.subjects; ++sub) {
        const std::string subject = "sub-" + padded(sub, subWidth);
        participants += subject + "\tsimulated\n";
        std::string subjectT1Path;  // the fMRIPrep anat/ of this participant: its first session's structural
        for (int ses = 1; ses <= o.sessions; ++ses) {
            SimulateOptions ro = o.run;
            ro.seed = bidsRunSeed(o.run.seed, sub, ses);
            std::unique_ptr<sim::Structural> own;
            if (!shared) own = std::make_unique<sim::Structural>(sim::loadStructural(ro));
            const sim::Structural& s = shared ? *shared : *own;
            const SimulatedRun run = sim::simulateWithStructural(ro, s);

            const std::string session = sessions ? "ses-" + padded(ses, 2) : "";
            const std::string rel = subject + "/" + (sessions ? session + "/" : "");
            const std::string stem = subject + (sessions ? "_" + session : "");
            if (taskSidecar.size() == 0) {
                const NiftiHeader& h = run.functional.header;
                taskSidecar.set("TaskName", o.task);
                taskSidecar.set("RepetitionTime", h.trSeconds());
                taskSidecar.set("EchoTime", 0.03);
                taskSidecar.set("SliceTiming", sliceTiming(h.dims[2], h.trSeconds()));
                taskSidecar.set("TaskDescription", "Blocks of 30 s of right-hand finger tapping while watching a flickering "
                                                   "checkerboard, alternating with 30 s of rest (simulated)");
                taskSidecar.set("Manufacturer", "boldcast simulate");
            }

            // Raw: anat, func (the moved head as acquired), events.
            makeDirectories(root + rel + "anat");
            makeDirectories(root + rel + "func");
            const std::string t1Path = root + rel + "anat/" + stem + "_T1w.nii.gz";
            NiftiImage t1 = run.structural;
            t1.header.xyztUnits = 2;  // mm
            if (shared && !sharedT1Path.empty()) {
                w.copy(sharedT1Path, t1Path);
            } else {
                w.nifti(t1Path, t1);
                if (shared) sharedT1Path = t1Path;
            }
            if (subjectT1Path.empty()) subjectT1Path = t1Path;
            const std::string funcStem = root + rel + "func/" + stem + "_" + task;
            w.nifti(funcStem + "_bold.nii.gz", acquiredRun(run));
            w.text(funcStem + "_events.tsv", sim::eventsTsv(run.events));
            if (sub == 1) {
                // Only adds to the top-level sidecar (a reader must merge the two).
                Json added = Json::object();
                added.set("Instructions", "Tap the fingers of your right hand while the checkerboard flickers; rest when it stops.");
                w.json(funcStem + "_bold.json", added);
            }

            // Truth.
            const std::string truthDir = truthRoot + rel + "func/";
            makeDirectories(truthDir);
            const std::string truthStem = truthDir + stem + "_" + task;
            w.nifti(truthStem + "_desc-truth_statmap.nii.gz", sim::truthImage(run));
            Json desc = run.description;
            Json entities = Json::object();
            entities.set("subject", subject);
            if (sessions) entities.set("session", session);
            entities.set("datasetSeed", Json(static_cast<unsigned long long>(o.run.seed)));
            desc.set("bids", entities);
            w.json(truthStem + "_simulation.json", desc);

            if (!o.fmriprep) continue;
            // fMRIPrep: the structural per participant (its first session's), the realigned run in
            // both spaces, masks and confounds per run.
            const std::string prepAnat = prepRoot + subject + "/anat/";
            const std::string prepFunc = prepRoot + rel + "func/";
            makeDirectories(prepFunc);
            if (ses == 1) {
                makeDirectories(prepAnat);
                w.link(subjectT1Path, prepAnat + subject + "_desc-preproc_T1w.nii.gz");
                const std::string maskPath = prepAnat + subject + "_desc-brain_mask.nii.gz";
                if (shared && !sharedMaskPath.empty()) {
                    w.copy(sharedMaskPath, maskPath);
                } else {
                    w.nifti(maskPath, structuralBrainMask(s, t1.header));
                    if (shared) sharedMaskPath = maskPath;
                }
                Json t1Json = Json::object();
                t1Json.set("SkullStripped", false);
                w.json(prepAnat + subject + "_desc-preproc_T1w.json", t1Json);
                // The T1w in MNI space, as fMRIPrep names it: the same image here.
                const std::string mni = prepAnat + subject + "_space-" + kMniSpace;
                w.link(prepAnat + subject + "_desc-preproc_T1w.nii.gz", mni + "_desc-preproc_T1w.nii.gz");
                w.link(maskPath, mni + "_desc-brain_mask.nii.gz");
                w.json(mni + "_desc-preproc_T1w.json", t1Json);
            }
            const std::string prepStem = prepFunc + stem + "_" + task;
            const bool lying = run.coregistration != identity4();
            const NiftiImage mask = lying ? coregistered(functionalBrainMask(run), run.coregistration) : functionalBrainMask(run);
            std::string firstBold, firstMask;
            for (const char* space : {"T1w", kMniSpace}) {
                const std::string spaced = prepStem + "_space-" + space;
                if (firstBold.empty()) {
                    firstBold = spaced + "_desc-preproc_bold.nii.gz";
                    firstMask = spaced + "_desc-brain_mask.nii.gz";
                    if (lying)
                        w.nifti(firstBold, coregistered(run.functional, run.coregistration));
                    else
                        w.nifti(firstBold, run.functional);
                    w.nifti(firstMask, mask);
                } else {
                    w.link(firstBold, spaced + "_desc-preproc_bold.nii.gz");
                    w.link(firstMask, spaced + "_desc-brain_mask.nii.gz");
                }
                Json boldJson = Json::object();
                boldJson.set("RepetitionTime", run.functional.header.trSeconds());
                boldJson.set("TaskName", o.task);
                boldJson.set("SkullStripped", false);
                boldJson.set("SliceTimingCorrected", false);
                boldJson.set("StartTime", 0.0);
                w.json(spaced + "_desc-preproc_bold.json", boldJson);
                Json maskJson = Json::object();
                maskJson.set("Type", "Brain");
                w.json(spaced + "_desc-brain_mask.json", maskJson);
            }
            const SimulatedConfounds confounds = simulatedConfounds(run);
            w.text(prepStem + "_desc-confounds_timeseries.tsv", confoundsTsv(confounds));
            w.json(prepStem + "_desc-confounds_timeseries.json", confounds.description);
        }
    }

    // The dataset's own files.
    Json description = Json::object();
    description.set("Name", "boldcast simulate: " + std::to_string(o.subjects) + " simulated participants, task " + o.task);
    description.set("BIDSVersion", kBidsVersion);
    description.set("DatasetType", "raw");
    description.set("License", "CC0");
    Json authors = Json::array();
    authors.push("boldcast simulate");
    authors.push("The boldcast authors");
    description.set("Authors", authors);
    description.set("GeneratedBy", generatedBy("boldcast simulate", o, "deterministic phantom runs with known activation"));
    w.json(root + "dataset_description.json", description);
    w.text(root + "README", readme(o));
    w.text(root + "CHANGES", "1.0.0 2026-01-01\n  - Written by boldcast simulate --bids.\n");
    w.text(root + "participants.tsv", participants);
    Json pj = Json::object();
    Json group = Json::object();
    group.set("Description", "how the participant's data were made");
    Json levels = Json::object();
    levels.set("simulated", "by boldcast simulate, with its own seed");
    group.set("Levels", levels);
    pj.set("group", group);
    w.json(root + "participants.json", pj);
    w.json(root + task + "_bold.json", taskSidecar);
    Json eventsJson = Json::object();
    Json trialType = Json::object();
    trialType.set("Description", "the condition of the block");
    Json ttLevels = Json::object();
    ttLevels.set("task", "finger tapping and a flickering checkerboard");
    trialType.set("Levels", ttLevels);
    eventsJson.set("trial_type", trialType);
    w.json(root + task + "_events.json", eventsJson);

    Json truthDesc = Json::object();
    truthDesc.set("Name", "boldcast simulate: the true activation of each run");
    truthDesc.set("BIDSVersion", kBidsVersion);
    truthDesc.set("DatasetType", "derivative");
    truthDesc.set("GeneratedBy", generatedBy("boldcast simulate", o, "truth maps (+1 positive, -1 negative) and simulation parameters"));
    w.json(truthRoot + "dataset_description.json", truthDesc);
    if (o.fmriprep) {
        Json prepDesc = Json::object();
        prepDesc.set("Name", "boldcast simulate: what fMRIPrep would give for these runs");
        prepDesc.set("BIDSVersion", kBidsVersion);
        prepDesc.set("DatasetType", "derivative");
        prepDesc.set("GeneratedBy", generatedBy(kFmriprepName, o, "the realigned runs (T1w and MNI152NLin2009cAsym coincide: "
                                                                  "the simulator's world is Colin27's), masks and confounds"));
        w.json(prepRoot + "dataset_description.json", prepDesc);
    }
    return w.paths;
}

}  // namespace

std::vector<std::string> writeSimulatedBids(const SimulateBidsOptions& options) {
    if (options.run.threads < 0) throw Error("simulate: threads = " + std::to_string(options.run.threads) + ": must be >= 0");
    if (options.run.threads > 0) {
        tbb::task_arena arena(options.run.threads);
        return arena.execute([&] { return writeBids(options); });
    }
    return writeBids(options);
}

}  // namespace boldcast
