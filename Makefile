# The two commands of the README: `make run` and `make test`.
# Each installs whatever pinned tool is missing first (scripts/setup.sh).

SHELL := bash
.SHELLFLAGS := -euo pipefail -c
export PATH := $(HOME)/.cargo/bin:$(PATH)

BIND ?= 127.0.0.1:8080

.PHONY: run test setup setup-run console fmt lint test-native test-wasm test-browser

## run: build the console in release and start the gateway on $(BIND)
run: setup-run console
	cargo build --release -p csa-gateway
	./target/release/csa-gateway --bind $(BIND) --dist dist --data-dir data/demo --demo

## test: format, lints, native tests, the core in Node, the console build, the browser test
test: setup fmt lint test-native test-wasm console test-browser
	@echo "make test: all checks passed"

setup:
	scripts/setup.sh

setup-run:
	WANT_BROWSER=0 scripts/setup.sh

console:
	trunk build --release

fmt:
	cargo fmt --all --check

lint:
	cargo clippy --workspace --all-targets -- -D warnings
	cargo clippy -p csa-core -p csa-frontend --target wasm32-unknown-unknown --all-targets -- -D warnings
	# The doc comments are the reference: their links must resolve.
	RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --document-private-items

test-native:
	cargo test --workspace

test-wasm:
	scripts/test-core-wasm.sh

test-browser:
	cargo test -p csa-tests --test console --test planner --test operations -- --ignored --test-threads 1 --nocapture
