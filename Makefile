VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test lint clean

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

DEMO := out/demo
WB := $(VENV)/bin/workbench

# The embedded default: a held-out mocap clip (punch: upright and facing the camera, the paper's
# frontal setting) rendered at 320x240 framing the upper body as the paper's videos do, the
# multi-frame upper-body pipeline run on it, and its accuracy against the rendered truth.
demo: $(STAMP)
	$(WB) dataset render --clip punch --view front --frames 60 --size 320x240 --framing upper --out $(DEMO)/clip
	$(WB) run pipelines/upper_body_multiframe.yaml --input $(DEMO)/clip --record $(DEMO)/upper_body.mcap
	$(WB) compare $(DEMO)/upper_body.mcap --report $(DEMO)/report
	@echo "recording: $(DEMO)/upper_body.mcap (open it in Foxglove); report: $(DEMO)/report/index.html"

test: $(STAMP)
	$(VENV)/bin/ruff check workbench plugins tests benchmarks
	$(VENV)/bin/mypy
	$(PY) -m pytest -q

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
