# Warnings for our own targets only (third-party headers are SYSTEM includes).
function(boldcast_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
endfunction()
