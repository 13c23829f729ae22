# snakemake --profile workflow/profiles/local: this machine, every core.
cores: all
keep-going: true
rerun-incomplete: true
printshellcmds: true
