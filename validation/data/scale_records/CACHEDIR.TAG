Signature: 8a477f597d28d172789f06886806bc55
# This file is a cache directory tag created by granresp: this folder holds its stage cache
# (results it can recompute), which backup tools honouring the tag leave out.
# granresp cache format: granresp-cache-2
# For information about cache directory tags, see https://bford.info/cachedir/
