# Inputs and options of workflow/Snakefile. Override any of them on the command line:
#   snakemake --cores 2 --config inputs='seg/t*.tif' out=results
# Paths are relative to the folder snakemake runs in (--directory).

# The frames: a glob pattern of label images (.tif, .tiff, .npy) or meshes (.vtp, .vtk, .ply, .rec).
inputs: "frames/*.tif"
# Output folder: OUT/frames/NAME/ per frame, the tables over all frames in OUT.
out: "results"
# The mechatlas binary (a name on PATH or a path).
mechatlas: "mechatlas"
# Options of `mechatlas infer` for every frame, as on its command line.
options: "--tension yd --pressure variational"
# Resources of one frame's job, for cluster executors (the local executor uses only threads).
threads: 2
mem_mb: 4000
runtime: 60
