# augur's two entry points: `make run` (build everything, run the main job) and `make test`.
CARGO ?= cargo
CC ?= cc
C_PLUGIN_FLAGS := -std=c99 -O2 -Wall -Wextra -shared -fPIC -I plugins/sdk/include

.PHONY: all vendor build build-release c-plugins run test bench fuzz clean tmux suite cuda-check

all: build

# MuJoCo 3.17.0 from its PyPI wheel (idempotent; never at run time).
vendor:
	@./plugins/vendor/vendor.sh

build: vendor
	$(CARGO) build --workspace
	@$(MAKE) --no-print-directory c-plugins PROFILE=debug

build-release: vendor
	$(CARGO) build --workspace --release
	@$(MAKE) --no-print-directory c-plugins PROFILE=release

# The C example plugins go beside the Rust plugins, in the build's plugin folder.
c-plugins:
	$(CC) $(C_PLUGIN_FLAGS) plugins/examples/c-pointmass/pointmass.c -o target/$(PROFILE)/libaugur_c_pointmass.so -lm
	$(CC) $(C_PLUGIN_FLAGS) plugins/examples/c-linear-policy/linear.c -o target/$(PROFILE)/libaugur_c_linear.so -lm

# The main job: list every plugin, validate each one found in the build folder, then open the
# workbench on a ready default (Sawyer reach, a PCDT training on the shipped dataset). Without
# a terminal on stdout it runs the headless tutorial instead.
run: build-release
	./target/release/augur plugins
	@for f in target/release/libaugur_*.so; do ./target/release/augur plugins validate "$$f" || exit 1; done
	@if [ -t 1 ]; then ./target/release/augur tui --demo; \
	else echo "make run: stdout is not a terminal, so the workbench does not open; running the headless tutorial (scripts/tutorial.rhai) instead"; \
	./target/release/augur run scripts/tutorial.rhai; fi

# The TUI's end-to-end test (tests/tui/tui_tmux.rs) drives the binary inside tmux.
tmux:
	@command -v tmux >/dev/null || (apt-get update && apt-get install -y tmux)

test: build tmux
	$(CARGO) test --workspace

# The generated D4RL-scale suite (every Table I dataset plus Sawyer) into the user data folder,
# both cores busy; re-running skips the files already there. SUITE_DIR=... writes elsewhere.
suite: build-release
	./target/release/augur collect --suite d4rl $(if $(SUITE_DIR),--out $(SUITE_DIR))

# The model plugins' `cuda` feature compiles without a GPU (a compile check: candle's CUDA kernels
# are built with nvcc from NVIDIA's PyPI wheels, plugins/vendor/cuda.sh). Its own target folder;
# about 20 min on 2 cores, most of it nvcc.
CUDA_ROOT_DIR := $(CURDIR)/plugins/vendor/cuda
cuda-check:
	@./plugins/vendor/cuda.sh
	CUDA_ROOT=$(CUDA_ROOT_DIR) CUDA_PATH=$(CUDA_ROOT_DIR) PATH=$(CUDA_ROOT_DIR)/bin:$$PATH CUDA_COMPUTE_CAP=80 \
	CPLUS_INCLUDE_PATH=$(CUDA_ROOT_DIR)/include/cccl \
	$(CARGO) check -p augur-model-pcdt -p augur-model-baselines \
	--features augur-model-pcdt/cuda,augur-model-baselines/cuda --target-dir target/cuda

bench: build-release
	$(CARGO) bench -p augur-env-bench --bench abi_overhead --bench env_throughput
	$(CARGO) bench --bench isolation_overhead

# Mutational fuzzing of the dataset, checkpoint and plugin-descriptor readers and of the rhai
# option maps, FUZZ_SECONDS (default 30) per harness; findings land in target/fuzz-findings/.
fuzz: build-release
	$(CARGO) bench --bench fuzz

clean:
	$(CARGO) clean
