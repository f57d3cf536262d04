# The documentation build (warnings are errors); the same command as docs/building_the_docs.rst.
SPHINXOPTS ?= -W --keep-going
SPHINXBUILD ?= python -m sphinx
SOURCEDIR = .
BUILDDIR = _build

.PHONY: html html-noplot clean

html:
	$(SPHINXBUILD) $(SPHINXOPTS) -b html "$(SOURCEDIR)" "$(BUILDDIR)/html"

html-noplot:
	$(SPHINXBUILD) $(SPHINXOPTS) -b html -D plot_gallery=0 "$(SOURCEDIR)" "$(BUILDDIR)/html"

clean:
	rm -rf "$(BUILDDIR)" auto_examples api/generated _generated sg_execution_times.rst
