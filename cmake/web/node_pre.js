// Prepended to the node test executables of the emscripten build (cmake/WebDeps.cmake).

// One preloaded worker per core, plus 8 for threads that the tests start themselves.
var boldcastPthreadPoolSize = require('os').cpus().length + 8;

Module['preRun'] = [function () {
  // getenv() sees the real environment (TMPDIR, BOLDCAST_FIXTURES, BOLDCAST_CPU_BASELINE),
  // not emscripten's default one.
  if (typeof ENV == 'object') {
    Object.assign(ENV, process.env);
    // getpid() is 42 in every emscripten process, so the per-process scratch folders of
    // tests/support (under $TMPDIR/boldcast-tests/<pid>/) would collide between the
    // test processes CTest runs in parallel: each gets a TMPDIR of its own.
    var path = require('path');
    var tmp = path.join(process.env.TMPDIR || require('os').tmpdir(), 'boldcast-tests', 'node-' + process.pid);
    require('fs').mkdirSync(tmp, { recursive: true });
    ENV['TMPDIR'] = tmp;
  }
}];
