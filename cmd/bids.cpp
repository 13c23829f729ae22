// boldcast bids BIDS_DIR OUTPUT_DIR participant|group [...]: the BIDS App (docs/bids-app.md).
#include <iostream>
#include <memory>

#include "boldcast/cohort.h"
#include "boldcast/error.h"
#include "boldcast/text.h"
#include "commands.h"

namespace boldcast::cmd {

namespace {
struct BidsCli {
    BidsAppOptions o;
    std::string confoundColumns;
};

std::string quoted(const std::string& s) {
    if (!s.empty() && s.find_first_of(" \t\n'\"\\$`*?[]{}()<>|&;#~") == std::string::npos) return s;
    std::string q = "'";
    for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
}

}  // namespace

Action addBids(CLI::App& app, int argc, char** argv) {
    auto c = std::make_shared<BidsCli>();
    BidsAppOptions& o = c->o;
    PrepOptions& p = o.prep;
    CLI::App* sub = app.add_subcommand("bids", "BIDS App: prep every run of a BIDS dataset (or fMRIPrep's derivatives) into a derivatives dataset");
    sub->add_option("bids_dir", o.bidsDir, "The BIDS dataset (with dataset_description.json)")->required();
    sub->add_option("output_dir", o.outputDir, "The derivatives dataset to write (as BIDS_DIR/derivatives/boldcast)")->required();
    sub->add_option("analysis_level", o.level, "participant (prep the runs) or group (the group report)")->required();
    sub->add_option("--participant-label", o.participants, "Participants to run (01 or sub-01; several allowed)");
    sub->add_option("--task", o.tasks, "Tasks to run (several allowed)");
    sub->add_option("--session", o.sessions, "Sessions to run (several allowed)");
    sub->add_option("--run", o.runs, "Run indices to run (several allowed; 1 selects run-01)");
    sub->add_option("--derivatives", o.derivatives, "fMRIPrep's output folder: take its preprocessed runs, masks, T1w and confounds");
    sub->add_option("--space", o.space, "fMRIPrep space (MNI152NLin2009cAsym, T1w, ...; SPACE:res-N for one resolution)")->capture_default_str();
    sub->add_flag("--skip-bids-validation", o.skipValidation, "Do not run bids-validator on BIDS_DIR");
    sub->add_option("--mode", p.mode, "events | design-free (default: events when the run has an events.tsv)");
    addPrepModelOptions(*sub, p);
    sub->add_option("--confound-strategy", p.confoundStrategy, "motion6 | motion24 | acompcor | wm-csf (needs --derivatives)");
    sub->add_option("--confound-columns", c->confoundColumns, "Confound columns a,b,... of fMRIPrep's table (needs --derivatives)");
    sub->add_option("--fd-censor", p.fdCensor, "Censor volumes whose framewise displacement exceeds MM (realignment's, or fMRIPrep's with --derivatives)");
    sub->add_option("--threads", o.threads, "Worker threads (0: all cores); outputs are identical at any count")->capture_default_str();
    sub->add_flag("--no-vdb", o.noVdb, "Write no .vdb");
    sub->add_flag("--no-reports", o.noReports, "Participant level: write no HTML (group writes the pages later)");
    sub->add_flag("--plan", o.plan, "Print the selected runs, their inputs and each job's threads and memory as JSON; write nothing");
    for (int i = 0; i < argc; ++i) o.commandLine += (i ? " " : "") + quoted(argv[i]);
    return [c, sub]() {
        // fMRIPrep's runs are realigned and in the structural's space already: neither step
        // runs on them unless asked for.
        if (!c->o.derivatives.empty()) {
            if (sub->get_option("--realign")->count() == 0) c->o.prep.realign = false;
            if (sub->get_option("--coregister")->count() == 0) c->o.prep.coregister = false;
        }
        if (c->o.threads < 0) throw FormatError("--threads", "", toString(c->o.threads), "must be >= 0");
        if (!c->confoundColumns.empty()) c->o.prep.confoundColumns = confoundColumnList(c->confoundColumns);
        try {
            return runBidsApp(c->o, std::cout, std::cerr);
        } catch (const BidsAppError& e) {
            std::cerr << "boldcast bids: error: " << e.what() << "\n";
            return 2;
        }
    };
}

}  // namespace boldcast::cmd
