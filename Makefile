# triad: build, test, run and benchmark.
# `make run` and `make test` first install what a fresh Debian 12 machine lacks.

CC      ?= cc
PKGS    := libmicrohttpd jansson sqlite3 libpng openblas lapacke cairo
DEBS    := build-essential pkg-config libmicrohttpd-dev libjansson-dev libsqlite3-dev \
           libpng-dev libopenblas-dev liblapacke-dev libcmocka-dev coinor-csdp chromium sqlite3 \
           nginx openssl \
           libcairo2-dev fonts-dejavu-core
BUILD   := build
WARN    := -std=c11 -Wall -Wextra -Wstrict-prototypes -Wwrite-strings -pedantic -Werror
OPT     ?= -O2 -g
# server/'s subsystem folders, bottom to top (server/README.md, Layout): each uses
# only those before it. One -I per folder, so includes stay bare.
SERVER_DIRS := core study store batch space match http api cli
CFLAGS  += $(OPT) $(WARN) -D_POSIX_C_SOURCE=200809L -MMD -MP -Ianalysis $(patsubst %,-Iserver/%,$(SERVER_DIRS))
ifdef SANITIZE
CFLAGS  += -fsanitize=$(SANITIZE) -fno-omit-frame-pointer
LDFLAGS += -fsanitize=$(SANITIZE)
endif
# LeakSanitizer skips the leaks that are not triad's (tests/lsan.supp): exported
# when SANITIZE is set, so the tests and the servers they spawn all read it.
LSAN_SUPP := suppressions=$(CURDIR)/tests/lsan.supp
ifdef SANITIZE
export LSAN_OPTIONS := $(LSAN_SUPP)$(if $(LSAN_OPTIONS),:$(LSAN_OPTIONS))
endif
PKG_CFLAGS = $(shell pkg-config --cflags $(PKGS) 2>/dev/null)
PKG_LIBS   = $(shell pkg-config --libs $(PKGS) 2>/dev/null) -lpthread -lm

ANALYSIS_SRC := $(wildcard analysis/*.c)
SERVER_SRC   := $(filter-out server/cli/main.c,$(wildcard $(patsubst %,server/%/*.c,$(SERVER_DIRS))))
LIB_OBJ      := $(patsubst %.c,$(BUILD)/obj/%.o,$(ANALYSIS_SRC) $(SERVER_SRC))
# The SQL migrations are compiled into the binary (sql/embed.sh).
SQL_SRC      := $(sort $(wildcard sql/*.sql))
LIB_OBJ      += $(BUILD)/obj/gen/migrations.o
TEST_SRC     := $(wildcard tests/test_*.c)
TEST_BIN     := $(patsubst tests/%.c,$(BUILD)/%,$(TEST_SRC))
BENCH_SRC    := $(wildcard tests/bench/bench_*.c)
BENCH_BIN    := $(patsubst tests/bench/%.c,$(BUILD)/%,$(BENCH_SRC))
STAMP_DEPS   := $(BUILD)/.deps-installed
STAMP_NPM    := tests/browser/node_modules/.installed

.PHONY: all deps run test unit integration browser bench clean valgrind fuzz fuzz-build check-variants
all: $(BUILD)/triad

# Debian packages: install what is missing as root, otherwise print the command.
deps: $(STAMP_DEPS)
$(STAMP_DEPS): Makefile
	@mkdir -p $(BUILD)
	@missing=""; for p in $(DEBS); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q 'ok installed' || missing="$$missing $$p"; done; \
	command -v node >/dev/null || missing="$$missing nodejs"; \
	command -v npm >/dev/null || missing="$$missing npm"; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing:$$missing"; \
	    apt-get -o DPkg::Lock::Timeout=900 update -qq && DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=900 install -y -qq $$missing || exit 1; \
	  else echo "missing Debian packages; run:  sudo apt-get install -y$$missing"; exit 1; fi; \
	fi
	@# node --test --test-concurrency needs Node >= 18.19 (Debian 12 ships 18.20).
	@node -e 'const [a, b] = process.versions.node.split(".").map(Number); process.exit(a > 18 || (a === 18 && b >= 19) ? 0 : 1)' \
	  || { echo "node $$(node --version) is too old: the tests need Node >= 18.19"; exit 1; }
	@touch $@

$(STAMP_NPM): tests/browser/package.json tests/browser/package-lock.json | $(STAMP_DEPS)
	cd tests/browser && npm ci --no-audit --no-fund --loglevel=error
	@touch $@

$(BUILD)/obj/%.o: %.c | $(STAMP_DEPS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(PKG_CFLAGS) -c $< -o $@

$(BUILD)/gen/migrations.c: $(SQL_SRC) sql/embed.sh
	@mkdir -p $(dir $@)
	sh sql/embed.sh $@ $(SQL_SRC)

$(BUILD)/obj/gen/migrations.o: $(BUILD)/gen/migrations.c | $(STAMP_DEPS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/libtriad.a: $(LIB_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(BUILD)/triad: $(BUILD)/obj/server/cli/main.o $(BUILD)/libtriad.a
	$(CC) $(LDFLAGS) -o $@ $^ $(PKG_LIBS)

$(BUILD)/test_%: tests/test_%.c $(BUILD)/libtriad.a
	@mkdir -p $(BUILD)/obj/tests
	$(CC) $(CFLAGS) $(PKG_CFLAGS) -MF $(BUILD)/obj/tests/test_$*.d -o $@ $< $(BUILD)/libtriad.a $(PKG_LIBS) -lcmocka

$(BUILD)/bench_%: tests/bench/bench_%.c $(BUILD)/libtriad.a
	@mkdir -p $(BUILD)/obj/tests
	$(CC) $(CFLAGS) $(PKG_CFLAGS) -MF $(BUILD)/obj/tests/bench_$*.d -o $@ $< $(BUILD)/libtriad.a $(PKG_LIBS)

# Every test: cmocka unit tests, then HTTP integration and browser tests (node:test).
test: unit integration browser

unit: $(TEST_BIN)
	@fail=0; for t in $(TEST_BIN); do echo "== $$t"; ./$$t || fail=1; done; exit $$fail

integration: $(BUILD)/triad $(STAMP_NPM)
	@if ls tests/integration/*.test.mjs >/dev/null 2>&1; then \
	  TRIAD_BIN=$(CURDIR)/$(BUILD)/triad node --test --test-concurrency=1 tests/integration/*.test.mjs; fi

browser: $(BUILD)/triad $(STAMP_NPM)
	@if ls tests/browser/*.test.mjs >/dev/null 2>&1; then \
	  TRIAD_BIN=$(CURDIR)/$(BUILD)/triad node --test --test-concurrency=1 tests/browser/*.test.mjs; fi

# Benchmarks print figures; they are never pass/fail timing tests.
bench: $(BENCH_BIN) $(BUILD)/triad
	@for b in $(BENCH_BIN); do echo "== $$b"; ./$$b || exit 1; done

# The demo experiment: config/demo.json, database under build/.
TRIAD_ADMIN_TOKEN ?= $(shell cat $(BUILD)/admin-token 2>/dev/null)
run: $(BUILD)/triad
	@test -s $(BUILD)/admin-token || head -c 18 /dev/urandom | base64 | tr '+/' '-_' > $(BUILD)/admin-token
	@echo "admin token: $$(cat $(BUILD)/admin-token)   (also in $(BUILD)/admin-token)"
	TRIAD_ADMIN_TOKEN=$$(cat $(BUILD)/admin-token) ./$(BUILD)/triad serve config/demo.json

# libFuzzer harnesses (tests/fuzz/fuzz_*.c), not part of `make test`: clang builds the
# library with ASan+UBSan into build-fuzz/, then each harness runs FUZZ_SECONDS from its
# seeds (tests/fuzz/corpus/NAME) into build-fuzz/corpus/NAME; crashes are saved as
# build-fuzz/crash-*. FUZZ_TARGETS picks some, e.g. make fuzz FUZZ_TARGETS="csv import".
FUZZ_SECONDS ?= 30
FUZZ_TARGETS ?= $(patsubst tests/fuzz/fuzz_%.c,%,$(wildcard tests/fuzz/fuzz_*.c))
FUZZ_FLAGS   := fuzzer-no-link,address,undefined
CLANG_DEBS   := clang libclang-rt-dev
fuzz: fuzz-build
	@for t in $(FUZZ_TARGETS); do echo "== fuzz_$$t ($(FUZZ_SECONDS) s)"; mkdir -p build-fuzz/corpus/$$t; \
	  d=tests/fuzz/$$t.dict; if test -f $$d; then d="-dict=$(CURDIR)/$$d"; else d=""; fi; \
	  (cd build-fuzz && LSAN_OPTIONS=$(LSAN_SUPP) ./fuzz_$$t -max_total_time=$(FUZZ_SECONDS) -timeout=20 -rss_limit_mb=3072 \
	    -print_final_stats=1 $$d corpus/$$t $(CURDIR)/tests/fuzz/corpus/$$t) || exit 1; done
fuzz-build:
	$(MAKE) --no-print-directory BUILD=build-fuzz CC=clang SANITIZE=$(FUZZ_FLAGS) DEBS="$(DEBS) $(CLANG_DEBS)" \
	  OPT="-O1 -g -fno-sanitize-recover=all" $(patsubst %,build-fuzz/fuzz_%,$(FUZZ_TARGETS))

$(BUILD)/fuzz_%: tests/fuzz/fuzz_%.c tests/fuzz/fuzz_util.h $(BUILD)/libtriad.a
	$(CC) $(CFLAGS) $(PKG_CFLAGS) -fsanitize=fuzzer -o $@ $< $(BUILD)/libtriad.a $(PKG_LIBS)

# The builds `make test` does not make, so that they cannot rot (.ci/run runs this
# before `make test`): ASan+UBSan with gcc into build-asan/, running CHECK_ASAN_TESTS
# with any UBSan report fatal; the same with clang into build-asan-clang/, compiled
# only (server, tests, benchmarks); every fuzz harness built and run CHECK_FUZZ_SECONDS.
VARIANT_SAN        := address,undefined
CHECK_ASAN_TESTS   ?= unit integration
CHECK_FUZZ_SECONDS ?= 5
check-variants:
	for t in $(CHECK_ASAN_TESTS); do UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
	  $(MAKE) --no-print-directory CC=gcc BUILD=build-asan SANITIZE=$(VARIANT_SAN) $$t || exit 1; done
	$(MAKE) --no-print-directory BUILD=build-asan-clang CC=clang SANITIZE=$(VARIANT_SAN) \
	  DEBS="$(DEBS) $(CLANG_DEBS)" build-asan-clang/triad \
	  $(patsubst tests/%.c,build-asan-clang/%,$(TEST_SRC)) $(patsubst tests/bench/%.c,build-asan-clang/%,$(BENCH_SRC))
	$(MAKE) --no-print-directory fuzz FUZZ_SECONDS=$(CHECK_FUZZ_SECONDS)

valgrind: $(TEST_BIN)
	@command -v valgrind >/dev/null || { echo "make valgrind needs valgrind:  apt-get install -y valgrind"; exit 1; }
	@for t in $(TEST_BIN); do valgrind --error-exitcode=1 --leak-check=full -q ./$$t || exit 1; done

clean:
	rm -rf $(BUILD)

-include $(shell find $(BUILD)/obj -name '*.d' 2>/dev/null)
