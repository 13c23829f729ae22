// boldcast verify FILE.bcv [--against FILE.vdb] [--json]
#include <iostream>
#include <memory>

#include "boldcast/bcv.h"
#include "boldcast/bcv_vdb.h"
#include "commands.h"

namespace boldcast::cmd {

namespace {
struct VerifyOptions {
    std::string file, against;
    bool json = false;
};
}  // namespace

Action addVerify(CLI::App& app) {
    auto o = std::make_shared<VerifyOptions>();
    CLI::App* sub = app.add_subcommand("verify", "Check every checksum and invariant of a .bcv file (exit 0 when sound)");
    sub->add_option("file", o->file, "The .bcv file")->required();
    sub->add_option("--against", o->against, "A .vdb written with it: check that both hold the same volumes");
    sub->add_flag("--json", o->json, "Print the summary as JSON");
    return [o]() {
        const auto f = BcvFile::open(o->file);
        f->verifyChecksums();
        verifyBcvInvariants(*f);
        Json s = Json::object();
        s.set("file", o->file);
        s.set("ok", true);
        s.set("sections", static_cast<unsigned long long>(f->sections().size()));
        s.set("bricks", static_cast<unsigned long long>(f->bricks().count()));
        s.set("timesteps", static_cast<long long>(f->timesteps()));
        if (!o->against.empty()) s.set("vdb", verifyBcvAgainstVdb(*f, o->against));
        if (o->json) {
            std::cout << s.dump(2) << "\n";
        } else {
            std::cout << o->file << ": ok (" << f->sections().size() << " sections checksummed; brick, octree and activity bounds hold";
            if (!o->against.empty()) std::cout << "; matches " << o->against;
            std::cout << ")\n";
        }
        return 0;
    };
}

}  // namespace boldcast::cmd
