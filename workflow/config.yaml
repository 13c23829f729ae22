# Every key the Snakefile reads (--configfile workflow/config.yaml, or --config key=value).
bids: ""               # the BIDS dataset (required)
output: ""             # the derivatives folder, e.g. <bids>/derivatives/boldcast (required)
derivatives: ""        # fMRIPrep's output folder: take its preprocessed runs and confounds
space: ""              # with derivatives: the space (default MNI152NLin2009cAsym)
participant_label: ""  # space separated, without sub-; empty: everyone
task: ""
session: ""
run: ""
prep_args: ""          # e.g. "--confound-strategy motion24 --fd-censor 0.5"
boldcast: boldcast     # the executable
