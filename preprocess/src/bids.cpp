// BIDS names, the dataset index, the inheritance principle, the run's events and structural.
#include "boldcast/bids.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "boldcast/error.h"
#include "boldcast/text.h"

namespace fs = std::filesystem;

namespace boldcast {

const std::vector<std::string>& bidsEntityOrder() {
    static const std::vector<std::string> order = {
        "sub",  "ses",  "sample", "task", "tracksys", "acq",   "nuc", "voi",   "ce",    "trc",   "stain",
        "rec",  "dir",  "run",    "mod",  "echo",     "flip",  "inv", "mt",    "part",  "proc",  "hemi",
        "space", "split", "recording", "chunk", "seg", "res", "den", "label", "desc"};
    return order;
}

namespace {

int entityRank(const std::string& key) {
    const auto& order = bidsEntityOrder();
    const auto it = std::find(order.begin(), order.end(), key);
    return it == order.end() ? -1 : static_cast<int>(it - order.begin());
}

bool alphanumeric(const std::string& s) {
    return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) != 0; });
}

bool digits(const std::string& s) {
    return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; });
}

bool isNifti(const BidsName& n) { return n.extension == ".nii" || n.extension == ".nii.gz"; }

std::string readText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "cannot open");
    std::ostringstream s;
    s << in.rdbuf();
    if (in.bad()) throw IoError(path, "read failed");
    return s.str();
}

// Folder components of a relative folder ("" is the root).
std::vector<std::string> components(const std::string& folder) {
    std::vector<std::string> parts;
    for (const auto& p : fs::path(folder)) {
        const std::string s = p.string();
        if (!s.empty() && s != ".") parts.push_back(s);
    }
    return parts;
}

// `ancestor` is `folder` or a folder above it (both relative to the root).
bool isAncestorOrSame(const std::string& ancestor, const std::string& folder) {
    const auto a = components(ancestor), f = components(folder);
    return a.size() <= f.size() && std::equal(a.begin(), a.end(), f.begin());
}

std::string joinList(const std::vector<std::string>& items) {
    std::string s;
    for (const std::string& i : items) s += (s.empty() ? "" : ", ") + i;
    return s;
}

}  // namespace

bool BidsName::has(const std::string& key) const {
    return std::any_of(entities.begin(), entities.end(), [&](const auto& e) { return e.first == key; });
}

std::string BidsName::get(const std::string& key) const {
    for (const auto& [k, v] : entities)
        if (k == key) return v;
    return "";
}

BidsName BidsName::with(const std::string& key, const std::string& value) const {
    BidsName n = *this;
    n.entities.erase(std::remove_if(n.entities.begin(), n.entities.end(), [&](const auto& e) { return e.first == key; }),
                     n.entities.end());
    if (value.empty()) return n;
    const int rank = entityRank(key);
    auto at = std::find_if(n.entities.begin(), n.entities.end(), [&](const auto& e) { return entityRank(e.first) > rank; });
    n.entities.insert(at, {key, value});
    return n;
}

std::string BidsName::stem() const {
    std::string s;
    for (const auto& [k, v] : entities) s += (s.empty() ? "" : "_") + k + "-" + v;
    return s;
}

std::string BidsName::filename() const {
    const std::string s = stem();
    return (s.empty() ? "" : s + "_") + suffix + extension;
}

BidsName parseBidsName(const std::string& filename) {
    const std::string base = fs::path(filename).filename().string();
    const size_t dot = base.find('.');
    BidsName n;
    n.extension = dot == std::string::npos ? "" : toLower(base.substr(dot));
    const std::string body = base.substr(0, dot);
    std::vector<std::string> parts;
    std::string cur;
    for (char c : body) {
        if (c == '_') {
            parts.push_back(cur);
            cur.clear();
        } else {
            cur += c;
        }
    }
    parts.push_back(cur);
    n.suffix = parts.back();
    parts.pop_back();
    if (n.suffix.find('-') != std::string::npos || !alphanumeric(n.suffix))
        throw FormatError(base, "suffix", n.suffix, "a BIDS name ends in an alphanumeric suffix after the last '_' (as _bold, _T1w)");
    int lastRank = -1;
    for (const std::string& p : parts) {
        const size_t dash = p.find('-');
        if (dash == std::string::npos) throw FormatError(base, "entity", p, "expected key-label (as sub-01)");
        const std::string key = p.substr(0, dash), label = p.substr(dash + 1);
        const int rank = entityRank(key);
        if (rank < 0) throw FormatError(base, "entity", p, "'" + key + "' is not a BIDS entity");
        if (!alphanumeric(label)) throw FormatError(base, "entity", p, "a label must be letters and digits only, and not empty");
        if ((key == "run" || key == "echo" || key == "flip" || key == "inv" || key == "split" || key == "chunk") && !digits(label))
            throw FormatError(base, "entity", p, "'" + key + "' takes a number");
        if (n.has(key)) throw FormatError(base, "entity", p, "'" + key + "' appears twice");
        if (rank < lastRank)
            throw FormatError(base, "entity", p, "'" + key + "' comes before '" + n.entities.back().first + "' in BIDS names");
        lastRank = rank;
        n.entities.emplace_back(key, label);
    }
    return n;
}

bool entitiesSubset(const BidsName& subset, const BidsName& full) {
    return std::all_of(subset.entities.begin(), subset.entities.end(),
                       [&](const auto& e) { return full.has(e.first) && full.get(e.first) == e.second; });
}

BidsLayout::BidsLayout(const std::string& root, bool requireDescription) {
    std::error_code ec;
    root_ = fs::path(root).lexically_normal().string();
    if (root_.size() > 1 && root_.back() == '/') root_.pop_back();
    if (!fs::is_directory(root_, ec)) throw IoError(root, "not a folder");
    if (requireDescription && !fs::is_regular_file(fs::path(root_) / "dataset_description.json", ec))
        throw FormatError(root, "dataset_description.json", "", "missing: a BIDS dataset has one at its top level");
    auto add = [&](const fs::path& p, const std::string& folder) {
        try {
            files_.push_back({p.string(), parseBidsName(p.filename().string())});
            folders_.push_back(folder);
        } catch (const FormatError&) {
            // Files whose names are not BIDS names (README, CHANGES, dataset_description.json)
            // carry no entities; a functional run with a bad name is reported by boldRuns().
        }
    };
    std::vector<fs::path> top;
    for (const auto& e : fs::directory_iterator(root_)) top.push_back(e.path());
    std::sort(top.begin(), top.end());
    for (const fs::path& p : top) {
        const std::string name = p.filename().string();
        if (fs::is_regular_file(p, ec)) add(p, "");
        if (!fs::is_directory(p, ec) || name.rfind("sub-", 0) != 0) continue;
        std::vector<fs::path> below;
        for (auto it = fs::recursive_directory_iterator(p, fs::directory_options::skip_permission_denied);
             it != fs::recursive_directory_iterator(); ++it) {
            if (it->path().filename().string().rfind('.', 0) == 0) {
                if (it->is_directory(ec)) it.disable_recursion_pending();
                continue;
            }
            if (it->is_regular_file(ec)) below.push_back(it->path());
        }
        std::sort(below.begin(), below.end());
        for (const fs::path& f : below) add(f, f.parent_path().lexically_relative(root_).string());
    }
}

std::vector<BidsRun> BidsLayout::boldRuns() const {
    std::vector<BidsRun> runs;
    std::error_code ec;
    std::vector<fs::path> subjects;
    for (const auto& e : fs::directory_iterator(root_))
        if (e.is_directory(ec) && e.path().filename().string().rfind("sub-", 0) == 0) subjects.push_back(e.path());
    std::sort(subjects.begin(), subjects.end());
    for (const fs::path& sub : subjects) {
        const std::string subject = sub.filename().string().substr(4);
        std::vector<std::pair<fs::path, std::string>> funcFolders;  // folder, session
        if (fs::is_directory(sub / "func", ec)) funcFolders.emplace_back(sub / "func", "");
        std::vector<fs::path> sessions;
        for (const auto& e : fs::directory_iterator(sub))
            if (e.is_directory(ec) && e.path().filename().string().rfind("ses-", 0) == 0) sessions.push_back(e.path());
        std::sort(sessions.begin(), sessions.end());
        for (const fs::path& ses : sessions)
            if (fs::is_directory(ses / "func", ec)) funcFolders.emplace_back(ses / "func", ses.filename().string().substr(4));
        for (const auto& [folder, session] : funcFolders) {
            std::vector<fs::path> bolds;
            for (const auto& e : fs::directory_iterator(folder)) {
                const std::string n = e.path().filename().string();
                if (e.is_regular_file(ec) && n[0] != '.' && (endsWithNoCase(n, "_bold.nii") || endsWithNoCase(n, "_bold.nii.gz")))
                    bolds.push_back(e.path());
            }
            std::sort(bolds.begin(), bolds.end());
            for (const fs::path& b : bolds) {
                BidsRun r;
                r.path = b.string();
                r.subject = subject;
                r.session = session;
                try {
                    r.name = parseBidsName(b.filename().string());
                    if (r.name.get("sub") != subject)
                        throw FormatError(b.filename().string(), "sub", r.name.get("sub"), "does not match its folder sub-" + subject);
                    if (r.name.get("ses") != session)
                        throw FormatError(b.filename().string(), "ses", r.name.get("ses"),
                                          session.empty() ? "a session entity outside a ses- folder"
                                                          : "does not match its folder ses-" + session);
                    if (!r.name.has("task")) throw FormatError(b.filename().string(), "task", "", "a functional run names its task");
                } catch (const FormatError& e) {
                    r.nameError = e.what();
                }
                runs.push_back(std::move(r));
            }
        }
    }
    return runs;
}

BidsMetadata BidsLayout::metadata(const std::string& target, const BidsName& name) const {
    const std::string folder = fs::path(target).parent_path().lexically_normal().lexically_relative(root_).string();
    struct Candidate {
        size_t depth, entities;
        const BidsFile* file;
    };
    std::vector<Candidate> found;
    for (size_t i = 0; i < files_.size(); ++i) {
        const BidsFile& f = files_[i];
        if (f.name.extension != ".json" || f.name.suffix != name.suffix || !entitiesSubset(f.name, name)) continue;
        if (!isAncestorOrSame(folders_[i], folder)) continue;
        found.push_back({components(folders_[i]).size(), f.name.entities.size(), &f});
    }
    std::sort(found.begin(), found.end(), [](const Candidate& a, const Candidate& b) {
        return a.depth != b.depth ? a.depth < b.depth : a.entities < b.entities;
    });
    BidsMetadata m;
    for (size_t i = 0; i < found.size(); ++i) {
        if (i > 0 && found[i].depth == found[i - 1].depth) {
            if (found[i].entities == found[i - 1].entities)
                throw FormatError(target, "sidecar", found[i - 1].file->path + " and " + found[i].file->path,
                                  "two sidecars apply at one level with as many entities, so neither overrides the other");
            m.warnings.push_back(found[i - 1].file->path + " and " + found[i].file->path +
                                 " both apply at one level (the spec allows one); the one with more entities overrides");
        }
        const std::string& path = found[i].file->path;
        const Json j = Json::parse(readText(path), path);
        if (!j.isObject()) throw FormatError(path, "", "", "a sidecar must be a JSON object");
        for (const auto& [k, v] : j.members()) m.merged.set(k, v);
        m.sources.push_back(path);
    }
    return m;
}

std::string BidsLayout::events(const std::string& boldPath, const BidsName& bold) const {
    const std::string folder = fs::path(boldPath).parent_path().lexically_normal().lexically_relative(root_).string();
    const BidsFile* best = nullptr;
    size_t bestDepth = 0, bestCount = 0;
    for (size_t i = 0; i < files_.size(); ++i) {
        const BidsFile& f = files_[i];
        if (f.name.suffix != "events" || f.name.extension != ".tsv" || !entitiesSubset(f.name, bold)) continue;
        if (!isAncestorOrSame(folders_[i], folder)) continue;
        const size_t depth = components(folders_[i]).size(), count = f.name.entities.size();
        if (best && depth == bestDepth && count == bestCount)
            throw FormatError(boldPath, "events", best->path + " and " + f.path, "two events tables apply equally");
        if (!best || depth > bestDepth || (depth == bestDepth && count > bestCount)) {
            best = &f;
            bestDepth = depth;
            bestCount = count;
        }
    }
    return best ? best->path : "";
}

std::vector<BidsFile> BidsLayout::niftiIn(const std::string& folder, const std::string& suffix, const BidsName& required,
                                          const std::vector<std::string>& absent) const {
    std::vector<BidsFile> out;
    const std::string want = fs::path(folder).lexically_normal().string();
    for (size_t i = 0; i < files_.size(); ++i) {
        const BidsFile& f = files_[i];
        if (folders_[i] != want || f.name.suffix != suffix || !isNifti(f.name) || !entitiesSubset(required, f.name)) continue;
        if (std::any_of(absent.begin(), absent.end(), [&](const std::string& k) { return f.name.has(k); })) continue;
        out.push_back(f);
    }
    return out;
}

BidsStructural BidsLayout::structural(const BidsRun& run, const std::string& suffix, const BidsName& required,
                                      const std::vector<std::string>& absent) const {
    const std::string sub = "sub-" + run.subject;
    std::vector<std::pair<std::string, std::string>> order;  // folder, session
    if (!run.session.empty()) order.emplace_back(sub + "/ses-" + run.session + "/anat", run.session);
    order.emplace_back(sub + "/anat", "");
    std::vector<std::string> others;
    std::error_code ec;
    if (fs::is_directory(fs::path(root_) / sub, ec))
        for (const auto& e : fs::directory_iterator(fs::path(root_) / sub)) {
            const std::string n = e.path().filename().string();
            if (e.is_directory(ec) && n.rfind("ses-", 0) == 0 && n.substr(4) != run.session) others.push_back(n.substr(4));
        }
    std::sort(others.begin(), others.end());
    for (const std::string& s : others) order.emplace_back(sub + "/ses-" + s + "/anat", s);

    std::vector<std::string> looked;
    for (size_t i = 0; i < order.size(); ++i) {
        const auto& [folder, session] = order[i];
        // A session's own structural must be of that session; the sessionless folder's, of none.
        BidsName want = required.with("ses", session);
        std::vector<std::string> absentHere = absent;
        if (session.empty()) absentHere.push_back("ses");
        const std::vector<BidsFile> found = niftiIn(folder, suffix, want, absentHere);
        looked.push_back(fs::path(root_).append(folder).string());
        if (found.empty()) continue;
        BidsStructural s;
        s.path = found.front().path;
        if (found.size() > 1) {
            std::vector<std::string> names;
            for (const BidsFile& f : found) names.push_back(fs::path(f.path).filename().string());
            s.warnings.push_back("several " + suffix + " images in " + folder + " (" + joinList(names) + "): using the first, " +
                                 names.front());
        }
        const bool otherSession = !session.empty() && session != run.session;
        if (otherSession)
            s.warnings.push_back("no " + suffix + " in " + (run.session.empty() ? "" : looked.front() + " or ") +
                                 fs::path(root_).append(sub + "/anat").string() + ": using session " + session + "'s " + s.path);
        return s;
    }
    throw FormatError(run.path, "sub", run.subject, "no " + suffix + " image for this run (looked in " + joinList(looked) + ")");
}

FmriprepLayout::FmriprepLayout(const std::string& root) : layout_(root, false) {}

namespace {

// The derivative's extra entities over the raw run's: only these may differ.
bool derivedFrom(const BidsName& derived, const BidsName& raw, const std::vector<std::string>& extra) {
    if (!entitiesSubset(raw, derived)) return false;
    for (const auto& [k, v] : derived.entities)
        if (!raw.has(k) && std::find(extra.begin(), extra.end(), k) == extra.end()) return false;
    return true;
}

std::string funcFolderOf(const BidsRun& run) {
    return "sub-" + run.subject + (run.session.empty() ? "" : "/ses-" + run.session) + "/func";
}

}  // namespace

std::vector<std::string> FmriprepLayout::spaces() const {
    std::vector<std::string> s;
    for (const BidsFile& f : layout_.files())
        if (f.name.suffix == "bold" && isNifti(f.name) && f.name.get("desc") == "preproc" && f.name.has("space"))
            s.push_back(f.name.get("space"));
    std::sort(s.begin(), s.end());
    s.erase(std::unique(s.begin(), s.end()), s.end());
    return s;
}

FmriprepRun FmriprepLayout::find(const BidsRun& run, const std::string& spaceArg) const {
    std::string space = spaceArg, res;
    const size_t colon = spaceArg.find(':');
    if (colon != std::string::npos) {
        space = spaceArg.substr(0, colon);
        const std::string r = spaceArg.substr(colon + 1);
        if (r.rfind("res-", 0) != 0 || !alphanumeric(r.substr(4)))
            throw FormatError("--space", "", spaceArg, "expected SPACE or SPACE:res-LABEL");
        res = r.substr(4);
    }
    const std::string folder = funcFolderOf(run);
    const std::vector<BidsFile> bolds = layout_.niftiIn(folder, "bold", run.name.with("desc", "preproc"));
    std::vector<BidsFile> matches;
    std::vector<std::string> spacesFound;
    for (const BidsFile& f : bolds) {
        if (!derivedFrom(f.name, run.name, {"space", "res", "den", "desc"})) continue;
        const std::string s = f.name.get("space");
        spacesFound.push_back(s.empty() ? "(none)" : s + (f.name.has("res") ? ":res-" + f.name.get("res") : ""));
        if (s == space && (res.empty() || f.name.get("res") == res)) matches.push_back(f);
    }
    const std::string where = (fs::path(layout_.root()) / folder).string();
    if (matches.empty())
        throw FormatError(run.path, "space", spaceArg,
                          "no desc-preproc_bold in this space for the run in " + where + " (spaces found for it: " +
                              (spacesFound.empty() ? std::string("none") : joinList(spacesFound)) + ")");
    if (matches.size() > 1) {
        std::vector<std::string> names;
        for (const BidsFile& f : matches) names.push_back(fs::path(f.path).filename().string());
        throw FormatError(run.path, "space", spaceArg,
                          "several desc-preproc_bold in this space (" + joinList(names) + "): choose one with --space " + space +
                              ":res-LABEL");
    }
    FmriprepRun r;
    const BidsFile& bold = matches.front();
    r.bold = bold.path;
    r.metadata = layout_.metadata(bold.path, bold.name);

    // The brain mask of the bold, on its grid: the same entities, desc-brain, suffix mask.
    const BidsName maskName = bold.name.with("desc", "brain");
    for (const BidsFile& f : layout_.niftiIn(folder, "mask", maskName))
        if (f.name.entities == maskName.entities) r.mask = f.path;
    if (r.mask.empty())
        r.warnings.push_back("no " + maskName.stem() + "_mask in " + where + ": prep makes its own brain mask");

    // The preprocessed T1w of the space: fMRIPrep names the T1w-space one without a space entity.
    BidsName t1wName;
    t1wName.entities = {{"sub", run.subject}};
    t1wName = t1wName.with("desc", "preproc");
    std::vector<std::string> absent;
    if (space == "T1w") absent.push_back("space");
    else t1wName = t1wName.with("space", space);
    const BidsStructural t1w = layout_.structural(run, "T1w", t1wName, absent);
    r.t1w = t1w.path;
    r.warnings.insert(r.warnings.end(), t1w.warnings.begin(), t1w.warnings.end());

    // The confounds table: the run's entities plus desc-confounds (fMRIPrep 20.2+: _timeseries, before: _regressors).
    const BidsName conf = run.name.with("desc", "confounds");
    for (const char* suffix : {"timeseries", "regressors"}) {
        for (const BidsFile& f : layout_.files())
            if (f.name.suffix == suffix && f.name.extension == ".tsv" && f.name.entities == conf.entities &&
                fs::path(f.path).parent_path() == fs::path(layout_.root()) / folder)
                r.confounds = f.path;
        if (!r.confounds.empty()) break;
    }
    return r;
}

}  // namespace boldcast
