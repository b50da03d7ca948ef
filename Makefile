# cloc: the two commands that matter are `make paper` and `make test`; both set up .venv if needed.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
CLOC   := $(BIN)/cloc
OUT    ?= results

.PHONY: all setup paper test test-slow bench lint clean

all: test

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "need $(PYTHON) on PATH (or make PYTHON=...)"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

setup: $(STAMP)

# make paper: independent parts run two at a time (PAPER_JOBS), each part's output printed when it
# ends; the designed controllers' runs wait for the designs; last, the Python API flow's CSVs are
# compared with the CLI's.
PAPER_JOBS ?= 2
PAPER_PARTS := paper-stability paper-design paper-predict paper-api paper-tune paper-campaign \
               paper-table2 paper-bode paper-simulate paper-export paper-designed
.PHONY: $(PAPER_PARTS)

paper: $(STAMP)
	$(MAKE) --no-print-directory -j$(PAPER_JOBS) --output-sync=target $(PAPER_PARTS)
	$(BIN)/python docs/api_flow.py --compare $(OUT)/api $(OUT)

paper-bode: $(STAMP)
	$(CLOC) bode configs/controllers/pid.yaml configs/controllers/cglp_pid.yaml \
	    configs/controllers/cglp_pi.yaml configs/controllers/cloc_pi_1.yaml \
	    configs/controllers/cloc_pi_2.yaml --plant configs/plant/spyder.yaml --out $(OUT)
	$(CLOC) bode configs/examples/clegg.yaml configs/examples/cglp_fore.yaml \
	    configs/examples/cloc_n2.yaml configs/examples/cascade3.yaml --harmonics 1,3,5,7,9,11 \
	    --out $(OUT)/examples

paper-tune: $(STAMP)
	$(CLOC) tune configs/tuning/cloc_pi_1.yaml --step 0.01 --out $(OUT)
	$(CLOC) tune configs/tuning/cloc_pi_2.yaml --step 0.01 --out $(OUT)
	$(CLOC) tune configs/tuning/cglp_pi_gsore.yaml --out $(OUT)
	$(CLOC) tune configs/tuning/cglp_fore_lead.yaml --out $(OUT)
	$(CLOC) tune configs/tuning/cglp_pi_loop.yaml --out $(OUT)
	$(CLOC) bode configs/controllers/cloc_pi_1_tuned.yaml configs/controllers/cloc_pi_2_tuned.yaml \
	    --plant configs/plant/spyder.yaml --out $(OUT)/tuned

paper-design: $(STAMP)
	$(CLOC) tune configs/tuning/cloc_pi_1_design.yaml --workers 2 --out $(OUT)
	$(CLOC) tune configs/tuning/cloc_pi_2_design.yaml --workers 2 --out $(OUT)
	$(CLOC) tune configs/tuning/voicecoil_cloc_design.yaml --workers 2 --out $(OUT)
	for n in 1 2; do sed 's#^plant: .*/configs/plant/#plant: ../plant/#; s#$(CURDIR)/configs/#configs/#g' \
	    $(OUT)/tune/cloc_pi_$${n}_designed/tuned.yaml > $(OUT)/tune/cloc_pi_$${n}_designed.yaml && \
	    { cmp -s $(OUT)/tune/cloc_pi_$${n}_designed.yaml configs/controllers/cloc_pi_$${n}_designed.yaml || \
	      { cp $(OUT)/tune/cloc_pi_$${n}_designed.yaml configs/controllers/cloc_pi_$${n}_designed.yaml; \
	        echo "configs/controllers/cloc_pi_$${n}_designed.yaml updated from the design"; }; } || exit 1; done

# runs of the designed controllers: after the design (which may update their specs)
paper-designed: paper-design
	$(CLOC) bode configs/controllers/cloc_pi_1_designed.yaml configs/controllers/cloc_pi_2_designed.yaml \
	    --plant configs/plant/spyder.yaml --out $(OUT)/designed
	$(CLOC) table2 configs/controllers/pid.yaml configs/controllers/cglp_pid.yaml \
	    configs/controllers/cglp_pi.yaml configs/controllers/cloc_pi_1_designed.yaml \
	    configs/controllers/cloc_pi_2_designed.yaml \
	    --experiment configs/experiments/spyder_disturbed.yaml --out $(OUT)/disturbed
	$(CLOC) campaign configs/campaigns/table2_robustness.yaml \
	    --experiment configs/experiments/spyder_disturbed.yaml \
	    --controller configs/controllers/pid.yaml --controller configs/controllers/cglp_pid.yaml \
	    --controller configs/controllers/cglp_pi.yaml \
	    --controller configs/controllers/cloc_pi_1_designed.yaml \
	    --controller configs/controllers/cloc_pi_2_designed.yaml --out $(OUT)/disturbed

paper-table2: $(STAMP)
	$(CLOC) table2 --out $(OUT)
	$(CLOC) table2 --experiment configs/experiments/spyder_exact.yaml --out $(OUT)/exact_model
	$(CLOC) table2 configs/controllers/pid.yaml configs/controllers/cglp_pid_realisable.yaml \
	    configs/controllers/cglp_pi_realisable.yaml configs/controllers/cloc_pi_1_realisable.yaml \
	    configs/controllers/cloc_pi_2_realisable.yaml --out $(OUT)/realisable
	$(CLOC) table2 --experiment configs/experiments/spyder_1mhz.yaml --out $(OUT)/oversampled
	$(CLOC) table2 --experiment configs/experiments/spyder_zoh.yaml --out $(OUT)/zoh

paper-campaign: $(STAMP)
	$(CLOC) campaign configs/campaigns/table2_robustness.yaml --out $(OUT)
	$(CLOC) campaign configs/campaigns/table2_robustness_realisable.yaml --out $(OUT)

paper-stability: $(STAMP)
	$(CLOC) stability configs/controllers/pid.yaml configs/controllers/cglp_pid.yaml \
	    configs/controllers/cglp_pi.yaml configs/controllers/cloc_pi_1.yaml \
	    configs/controllers/cloc_pi_2.yaml --plant configs/plant/spyder.yaml --seed 0 --out $(OUT)
	$(CLOC) stability --sampled --experiment configs/experiments/spyder_exact.yaml --seed 0 \
	    --out $(OUT)/sampled_exact

paper-simulate: $(STAMP)
	for ref in step 1 2 3 steady; do $(CLOC) simulate --reference $$ref --out $(OUT) || exit 1; done

paper-export: $(STAMP)
	$(CLOC) export --verify --out $(OUT)

paper-predict: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(CLOC) predict --validate --references --out $(OUT)

paper-api: $(STAMP)
	$(BIN)/python docs/api_flow.py $(OUT)/api

# pytest-xdist with one BLAS thread per worker (not workers x N threads).
# make test: one worker more than cores (tests that wait on a dask scheduler, pool workers or a
# subprocess leave a core idle; measured on 2 cores: 2 workers 128.8 s, 3 workers 120.5 s),
# --dist loadfile, each test file on one worker (its module fixtures computed once);
# make test-slow: one worker per core, --dist worksteal, a few long independent tests spread
# PYTHONDONTWRITEBYTECODE is cleared for the tests: with it set (as some CI images do) every
# xdist worker and every subprocess recompiles cloc_cli and pytest re-rewrites every test module
# (collection 7.2 s instead of 4.2 s per worker)
TEST_WORKERS ?= $(shell echo $$(( $$(nproc 2>/dev/null || echo 1) + 1 )))
test: $(STAMP)
	PYTHONDONTWRITEBYTECODE= OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q -m "not slow" \
	    -n $(TEST_WORKERS) --dist loadfile

test-slow: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q -m slow -n auto --dist worksteal

bench: $(STAMP)
	$(BIN)/python -m bench

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) build *.egg-info
