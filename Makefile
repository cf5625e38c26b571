# Makefile: builds bin/stf, bin/stf-master, bin/stf-worker, the tests and the benchmarks.
# `make deps` installs the Debian packages; `make test`, `make demo`, `make bench`, `make study`.
# SANITIZE=address,undefined builds everything with those sanitizers (in a separate build dir).

CC      ?= cc
CXX     ?= c++
SANITIZE ?=
V       ?= 0
OPT     ?= -O2

comma := ,
empty :=
space := $(empty) $(empty)
ifeq ($(SANITIZE),)
BUILD   := build/release
else
BUILD   := build/san-$(subst $(comma),-,$(SANITIZE))
endif
BIN     := bin

WARN    := -Wall -Wextra -Wshadow -Wmissing-prototypes -Wstrict-prototypes -Wvla
CFLAGS  := -std=c17 -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE $(OPT) -ffp-contract=off -g $(WARN) -iquote . -MMD -MP
CXXFLAGS:= -std=c++17 $(OPT) -g -Wall -Wextra -iquote . -MMD -MP
LDLIBS  := -lzmq -linih -lsqlite3 -lmicrohttpd -lm -lpthread -ldl
OIIO_LIBS := -lOpenImageIO -lOpenImageIO_Util
# The OBJ reader (common/obj_tinyobj.cpp, C++) for the programs that read meshes, and Embree for
# those that trace them; bin/stf-worker never reads a file, bin/stf-master never traces a ray.
OBJ_LIBS := -ltinyobjloader -lstdc++
EMBREE_LIBS := -lembree3
LIBS_stf        := $(OBJ_LIBS) $(EMBREE_LIBS)
LIBS_stf-master := $(OBJ_LIBS)
LIBS_stf-worker := $(EMBREE_LIBS)
LIBS_stf-study  := $(OBJ_LIBS) $(EMBREE_LIBS)
ifneq ($(SANITIZE),)
CFLAGS  += -fsanitize=$(SANITIZE) -fno-omit-frame-pointer -fno-sanitize-recover=undefined
CXXFLAGS+= -fsanitize=$(SANITIZE) -fno-omit-frame-pointer
LDFLAGS += -fsanitize=$(SANITIZE)
endif

# The renderer's per-sample path crosses modules: render.c calls the static scene (geom.c), the
# sampler (sobol.c), the kernels (gas.c) and the particle map (kdtree.c) for every sample. Their
# objects also carry GCC's intermediate code (-flto, fat: the tests link their plain code), and
# the programs link with -flto, so that those calls are inlined into the renderer's per-ISA
# clones as if the modules were one file. The same IEEE operations in the same order
# (-ffp-contract=off is kept per function), so the same bits; about 7 % less CPU a frame
# (docs/measurements.md). Only with GCC (the clones are GCC's), and not under SANITIZE, whose
# builds are for finding faults.
CC_IS_GCC := $(shell $(CC) -v 2>&1 | grep -c '^gcc version')
ifeq ($(SANITIZE)$(CC_IS_GCC),1)
LTO_OBJS := $(patsubst %,$(BUILD)/%.o,worker/render worker/geom worker/gas worker/kdtree common/sobol)
LTO_CFLAGS := -flto -ffat-lto-objects
PROG_LDFLAGS := -flto=2 $(OPT)
endif

ifeq ($(V),0)
Q := @
else
Q :=
endif

# One static library per layer, common <- protocol <- worker <- master: a layer's objects may
# use only its own layer and those below it (make check-layers checks includes and links).
LAYERS  := common protocol worker master
layer_objs = $(patsubst %.c,$(BUILD)/%.o,$(filter-out %_main.c,$(wildcard $(1)/*.c))) \
             $(patsubst %.cpp,$(BUILD)/%.o,$(filter-out %_oiio.cpp,$(wildcard $(1)/*.cpp)))
LIB_common   := $(BUILD)/libcommon.a
LIB_protocol := $(BUILD)/libprotocol.a
LIB_worker   := $(BUILD)/libworker.a
LIB_master   := $(BUILD)/libmaster.a
$(foreach l,$(LAYERS),$(eval $(LIB_$(l)): $(call layer_objs,$(l))))
# Link order: highest layer first, so each archive resolves against the ones after it.
ALL_LIBS := $(LIB_master) $(LIB_worker) $(LIB_protocol) $(LIB_common)

# Each program and the layers it links (highest first). bin/stf renders in-process, so it needs
# the worker layer; bin/stf-master never traces a ray and bin/stf-worker never runs dynamics.
PROG_stf        := master/stf_main.c
PROG_stf-master := master/stf_master_main.c
PROG_stf-worker := worker/stf_worker_main.c
PROG_stf-study  := tests/study_main.c
LAYERS_stf        := master worker protocol common
LAYERS_stf-master := master protocol common
LAYERS_stf-worker := worker protocol common
LAYERS_stf-study  := master worker protocol common
PROG_NAMES := stf stf-master stf-worker stf-study
PROGS   := $(PROG_NAMES:%=$(BIN)/%)
# OpenImageIO's shim is a module of its own, loaded by common/image.c on first use (next to the
# programs, or from this tree's bin/ for the tests), so that only image work pays its start-up.
IMAGE_MOD := $(BIN)/stf-oiio.so
VDB_MOD := $(BIN)/stf-vdb.so
VDB_LIBS := -lopenvdb -ltbb -lImath
TESTS_C := $(wildcard tests/test_*.c)
TESTS   := $(TESTS_C:tests/%.c=$(BUILD)/tests/%)
BENCHES := $(patsubst tests/%.c,$(BUILD)/tests/%,$(wildcard tests/bench_*.c)) \
           $(patsubst tests/%.cpp,$(BUILD)/tests/%,$(wildcard tests/bench_*.cpp))

# Debian packages, in two sets (docs: README's Dependencies). DEB_PKGS is what building and
# running need (`make deps`, all that `make demo` installs); TEST_PKGS adds what the tests, the
# benchmarks, the study and the fuzzers need (`make test-deps`, which `make test` runs).
DEB_PKGS := build-essential pkg-config libopenimageio-dev openimageio-tools libinih-dev \
            libzmq3-dev libsqlite3-dev libmicrohttpd-dev xxd help2man libembree-dev \
            libtinyobjloader-dev libopenvdb-dev libboost-dev
TEST_PKGS := libcmocka-dev python3 bsdextrautils sqlite3 gnuplot-nox libnanoflann-dev \
            chromium curl slurm-wlm munge clang-14 libclang-rt-14-dev strace man-db blender \
            python3-numpy python3-openimageio

.PHONY: all deps test-deps test demo bench study clean check-layers tests-build fuzz soak \
        man install uninstall
# The layers\' archive rules come first, so plain `make` would build only libcommon.a.
.DEFAULT_GOAL := all
# Objects are kept even when only a chain of rules made them (fuzz and replay objects)
.SECONDARY:
all: $(PROGS) $(IMAGE_MOD) $(VDB_MOD) man

# The flags file makes every object rebuild when the compiler flags change.
FLAGS_FILE := $(BUILD)/.flags
FLAGS_LINE := $(CC) $(CFLAGS) $(CXXFLAGS) $(LDFLAGS) $(LTO_CFLAGS) $(LTO_OBJS) $(PROG_LDFLAGS)
$(shell mkdir -p $(BUILD) && echo '$(FLAGS_LINE)' | cmp -s - $(FLAGS_FILE) || echo '$(FLAGS_LINE)' > $(FLAGS_FILE))

# bin/ is shared by every build; the stamp names the build it was linked from, so switching
# between SANITIZE and plain builds relinks the programs.
BIN_STAMP := $(BIN)/.build
$(shell mkdir -p $(BIN) && echo '$(BUILD)' | cmp -s - $(BIN_STAMP) || echo '$(BUILD)' > $(BIN_STAMP))

$(BUILD)/%.o: %.c $(FLAGS_FILE)
	@mkdir -p $(dir $@)
	@[ "$(V)" = 0 ] && echo "  CC    $<" || true
	$(Q)$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/%.o: %.cpp $(FLAGS_FILE)
	@mkdir -p $(dir $@)
	@[ "$(V)" = 0 ] && echo "  CXX   $<" || true
	$(Q)$(CXX) $(CXXFLAGS) -c $< -o $@

# The modules' objects: position-independent, exporting only their table (image_module_v3).
# Not so OpenVDB's shim: OpenVDB's headers define statics that its library shares by symbol
# (the grid registry), and hidden copies of them crashed openvdb::initialize().
PIC_VIS := -fvisibility=hidden
$(BUILD)/pic/common/vdb_openvdb.o: PIC_VIS :=
$(BUILD)/pic/%.o: %.cpp $(FLAGS_FILE)
	@mkdir -p $(dir $@)
	@[ "$(V)" = 0 ] && echo "  CXX   $< (module)" || true
	$(Q)$(CXX) $(CXXFLAGS) -fPIC $(PIC_VIS) -c $< -o $@
$(BUILD)/pic/%.o: %.c $(FLAGS_FILE)
	@mkdir -p $(dir $@)
	@[ "$(V)" = 0 ] && echo "  CC    $< (module)" || true
	$(Q)$(CC) $(CFLAGS) -fPIC $(PIC_VIS) -c $< -o $@
# It is linked twice: the second link names first the libraries of its dependencies that carry
# the most symbol relocations (scripts/link-first.sh), so that they head the search list that
# dlopen walks for every symbol, which makes loading it about 0.1 CPU s cheaper (measurements.md).
$(IMAGE_MOD): $(BUILD)/pic/common/image_oiio.o $(BUILD)/pic/common/xalloc.o scripts/link-first.sh $(BIN_STAMP)
	@mkdir -p $(BIN)
	@[ "$(V)" = 0 ] && echo "  LINK  $@" || true
	$(Q)$(CXX) -shared $(LDFLAGS) $(filter %.o,$^) $(OIIO_LIBS) -o $@.plain
	$(Q)first=$$(scripts/link-first.sh $@.plain) && rm -f $@.plain && \
	  $(CXX) -shared $(LDFLAGS) $(filter %.o,$^) \
	    $${first:+-Wl,--push-state,--no-as-needed $$first -Wl,--pop-state} $(OIIO_LIBS) -o $@
# OpenVDB's shim, likewise (common/vdb.c): only a process that reads a .vdb cache loads
# OpenVDB, TBB and Blosc.
$(VDB_MOD): $(BUILD)/pic/common/vdb_openvdb.o $(BUILD)/pic/common/pset.o $(BUILD)/pic/common/xalloc.o $(BIN_STAMP)
	@mkdir -p $(BIN)
	@[ "$(V)" = 0 ] && echo "  LINK  $@" || true
	$(Q)$(CXX) -shared $(LDFLAGS) $(filter %.o,$^) $(VDB_LIBS) -o $@
$(LTO_OBJS): CFLAGS += $(LTO_CFLAGS)
$(BUILD)/common/module.o: CFLAGS += -DSTF_BUILD_BIN='"$(CURDIR)/$(BIN)"'

$(BUILD)/lib%.a:
	$(Q)rm -f $@ && ar rcs $@ $^

# The dashboard's page files, compiled into libmaster as byte arrays (xxd -i) and served from
# memory by master/http.c.
DASH_FILES := master/dash/index.html master/dash/dash.js master/dash/dash.css
DASH_OBJ   := $(BUILD)/gen/dash_assets.o
$(BUILD)/gen/dash_assets.c: $(DASH_FILES)
	@mkdir -p $(dir $@)
	@[ "$(V)" = 0 ] && echo "  XXD   $(DASH_FILES)" || true
	$(Q)for f in $(DASH_FILES); do xxd -i $$f || exit 1; done > $@.tmp && mv $@.tmp $@
$(DASH_OBJ): $(BUILD)/gen/dash_assets.c $(FLAGS_FILE)
	$(Q)$(CC) $(CFLAGS) -c $< -o $@
$(LIB_master): $(DASH_OBJ)

# Each program links its main object with its own layers' libraries only.
define prog_rule
$(BIN)/$(1): $(BUILD)/$(PROG_$(1):.c=.o) $(foreach l,$(LAYERS_$(1)),$(LIB_$(l))) $(BIN_STAMP)
	@mkdir -p $(BIN)
	@[ "$(V)" = 0 ] && echo "  LINK  $$@" || true
	$(Q)$(CC) $(LDFLAGS) $(PROG_LDFLAGS) $(BUILD)/$(PROG_$(1):.c=.o) $(foreach l,$(LAYERS_$(1)),$(LIB_$(l))) $(LIBS_$(1)) $(LDLIBS) -o $$@
endef
$(foreach p,$(PROG_NAMES),$(eval $(call prog_rule,$(p))))

# Tests may use any layer.
$(BUILD)/tests/%: $(BUILD)/tests/%.o $(ALL_LIBS)
	@[ "$(V)" = 0 ] && echo "  LINK  $@" || true
	$(Q)$(CXX) $(LDFLAGS) $^ $(OBJ_LIBS) $(EMBREE_LIBS) $(LDLIBS) -lcmocka -o $@

$(BUILD)/tests/bench_%: $(BUILD)/tests/bench_%.o $(ALL_LIBS)
	$(Q)$(CXX) $(LDFLAGS) $^ $(OBJ_LIBS) $(EMBREE_LIBS) $(LDLIBS) -o $@

# The tests' VDB points writer and reader, on OpenVDB's own API (tests/e2e_caches.sh, make bench).
VDB_TOOL := $(BUILD)/tests/vdb_write
$(VDB_TOOL): $(BUILD)/tests/vdb_write.o
	@[ "$(V)" = 0 ] && echo "  LINK  $@" || true
	$(Q)$(CXX) $(LDFLAGS) $^ $(VDB_LIBS) -o $@

# Our camera's projection of given points, for the Blender exporter's test (tests/e2e_blender.sh).
CAM_TOOL := $(BUILD)/tests/cam_project

# The fault soak's pixel check (tests/soak.py runs it).
SOAK_TOOLS := $(BUILD)/tests/soak_compare
$(BUILD)/tests/soak_%: $(BUILD)/tests/soak_%.o $(ALL_LIBS)
	$(Q)$(CXX) $(LDFLAGS) $^ $(OBJ_LIBS) $(EMBREE_LIBS) $(LDLIBS) -o $@

# Fails on an include that points up a layer, or a program that links a layer it must not.
# Like test, it installs any missing package first, so that it also works on a bare machine:
# the programs it reads must build.
check-layers: deps
	$(Q)$(MAKE) --no-print-directory $(PROGS)
	$(Q)LIBS="$(foreach l,$(LAYERS),$(l)=$(LIB_$(l)))" \
	  PROGS="$(foreach p,$(PROG_NAMES),$(p)=$(subst $(space),+,$(LAYERS_$(p))))" \
	  BIN=$(BIN) scripts/check-layers.sh

# Missing Debian packages are installed non-interactively (root, or via sudo when available).
define install_missing
@missing=$$(for p in $(1); do dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q 'ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "make $@: installing $$missing"; \
	  SUDO=; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  $$SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -q && \
	  $$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q $$missing; \
	fi
endef
deps:
	$(call install_missing,$(DEB_PKGS))
test-deps:
	$(call install_missing,$(DEB_PKGS) $(TEST_PKGS))

test: test-deps
	$(Q)$(MAKE) --no-print-directory all tests-build
	$(Q)$(MAKE) --no-print-directory check-layers
	$(Q)BUILD=$(BUILD) tests/run.sh

# Fuzzing. Each target is tests/fuzz_NAME.c (every protocol decoder, the scene parser, the key
# file reader) over the C sources of common/ and protocol/. `make fuzz` builds them with
# clang-14's libFuzzer under ASan and UBSan and runs each for FUZZ_EXECS inputs, starting from
# the committed seeds in tests/corpus/NAME (what it finds goes to build/fuzz/corpus/NAME, a
# crash to build/fuzz/crash-NAME-*). `make test` replays tests/corpus under gcc's ASan and UBSan
# (tests/fuzz_replay.c), whatever SANITIZE says.
FUZZ_NAMES  := proto scene auth
FUZZ_EXECS  ?= 10000000
FUZZ_CC     ?= clang-14
FUZZ_DIR    := build/fuzz
REPLAY_DIR  := $(BUILD)/replay
FUZZ_SRCS   := $(wildcard common/*.c protocol/*.c)
FUZZ_BASE   := -std=c17 -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE -g -O1 -iquote . \
               -fno-omit-frame-pointer -fno-sanitize-recover=undefined -MMD -MP
FUZZ_LIBS   := -lzmq -linih -lm -lpthread
FUZZERS     := $(FUZZ_NAMES:%=$(FUZZ_DIR)/fuzz_%)
REPLAYS     := $(FUZZ_NAMES:%=$(REPLAY_DIR)/fuzz_%)

# An LD_PRELOAD library that makes the master's WAL syncs fail on demand (tests/failsync.c),
# built without sanitizers so that it loads into any build of the master.
PRELOADS := $(BUILD)/tests/failsync.so
$(BUILD)/tests/failsync.so: tests/failsync.c
	@mkdir -p $(dir $@)
	$(Q)$(CC) -std=c17 -D_GNU_SOURCE -O1 -Wall -Wextra -fPIC -shared $< -o $@

tests-build: $(TESTS) $(PROGS) $(IMAGE_MOD) $(VDB_MOD) $(VDB_TOOL) $(CAM_TOOL) $(REPLAYS) $(SOAK_TOOLS) $(PRELOADS)

$(FUZZ_DIR)/%.o: %.c
	@mkdir -p $(dir $@)
	@[ "$(V)" = 0 ] && echo "  FUZZCC $<" || true
	$(Q)$(FUZZ_CC) $(FUZZ_BASE) -fsanitize=fuzzer-no-link,address,undefined -c $< -o $@

$(REPLAY_DIR)/%.o: %.c
	@mkdir -p $(dir $@)
	@[ "$(V)" = 0 ] && echo "  CC    $< (replay)" || true
	$(Q)$(CC) $(FUZZ_BASE) -fsanitize=address,undefined -c $< -o $@

$(FUZZ_DIR)/fuzz_%: $(FUZZ_DIR)/tests/fuzz_%.o $(FUZZ_SRCS:%.c=$(FUZZ_DIR)/%.o)
	$(Q)$(FUZZ_CC) -fsanitize=fuzzer,address,undefined $^ $(FUZZ_LIBS) -o $@

$(REPLAY_DIR)/fuzz_%: $(REPLAY_DIR)/tests/fuzz_%.o $(REPLAY_DIR)/tests/fuzz_replay.o \
                      $(FUZZ_SRCS:%.c=$(REPLAY_DIR)/%.o)
	$(Q)$(CC) -fsanitize=address,undefined $^ $(FUZZ_LIBS) -o $@

# Fails if any target crashes; prints libFuzzer's own "Done N runs" line for each, then
# "fuzz_NAME: N execs, C crashes" (C: the artifacts this run left: crash, leak, timeout, oom;
# libFuzzer stops at the first, so 0 or 1).
fuzz: test-deps
	$(Q)$(MAKE) -s --no-print-directory $(FUZZERS)
	$(Q)fail=0; for t in $(FUZZ_NAMES); do \
	  mkdir -p $(FUZZ_DIR)/corpus/$$t; rm -f $(FUZZ_DIR)/crash-$$t-*; \
	  echo "== fuzz_$$t: -runs=$(FUZZ_EXECS)"; \
	  $(FUZZ_DIR)/fuzz_$$t -runs=$(FUZZ_EXECS) -timeout=10 -rss_limit_mb=2048 \
	       -print_final_stats=1 -artifact_prefix=$(FUZZ_DIR)/crash-$$t- \
	       $(FUZZ_DIR)/corpus/$$t tests/corpus/$$t >$(FUZZ_DIR)/fuzz_$$t.log 2>&1; rc=$$?; \
	  crashes=$$(ls $(FUZZ_DIR)/crash-$$t-* 2>/dev/null | wc -l); \
	  execs=$$(sed -n 's/^stat::number_of_executed_units: *//p' $(FUZZ_DIR)/fuzz_$$t.log); \
	  if [ $$rc = 0 ] && [ $$crashes = 0 ]; then \
	    grep -E '^Done [0-9]+ runs|^stat::(new_units_added|peak_rss)' $(FUZZ_DIR)/fuzz_$$t.log; \
	  else \
	    echo "FAILED: fuzz_$$t (exit $$rc, log: $(FUZZ_DIR)/fuzz_$$t.log)"; tail -n 30 $(FUZZ_DIR)/fuzz_$$t.log; fail=1; \
	  fi; \
	  echo "fuzz_$$t: $${execs:-?} execs, $$crashes crashes"; \
	done; exit $$fail

# 100 faults on a master and 3 workers over loopback TCP (tests/soak.py; SOAK_SEED, SOAK_FAULTS).
SOAK_SEED   ?= 1
SOAK_FAULTS ?= 100
soak: test-deps
	$(Q)$(MAKE) --no-print-directory all $(SOAK_TOOLS)
	$(Q)python3 tests/soak.py --faults $(SOAK_FAULTS) --seed $(SOAK_SEED) --build $(BUILD)

bench: test-deps
	$(Q)$(MAKE) --no-print-directory all $(BENCHES) $(VDB_TOOL)
	$(Q)BUILD=$(BUILD) scripts/bench.sh

demo: deps
	$(Q)$(MAKE) --no-print-directory all
	$(Q)scripts/demo.sh

study: test-deps
	$(Q)$(MAKE) --no-print-directory all
	$(Q)scripts/study.sh

# Man pages, from each program's --help (scripts/man.sh, Debian's help2man): built, never
# committed.
MAN_PROGS := stf stf-master stf-worker
MAN_DIR   := $(BUILD)/man
MANS      := $(MAN_PROGS:%=$(MAN_DIR)/%.1)
STF_VERSION ?= $(shell git describe --always --tags 2>/dev/null || echo unreleased)
man: $(MANS)
$(MAN_DIR)/%.1: $(BIN)/% $(IMAGE_MOD) scripts/man.sh
	@mkdir -p $(MAN_DIR)
	@[ "$(V)" = 0 ] && echo "  MAN   $@" || true
	$(Q)scripts/man.sh $(BIN)/$* $@ $(STF_VERSION)

# make install PREFIX=/usr/local DESTDIR=: the programs in PREFIX/bin, the modules they load
# on first use in PREFIX/lib/spacetime-farm/ (common/module.c looks there, beside ../lib of the
# program), the farm scripts in PREFIX/share/spacetime-farm/ and the man pages. make uninstall
# removes exactly these files, then the project's own folders if they are empty.
PREFIX  ?= /usr/local
DESTDIR ?=
INSTALL_PROGS   := stf stf-master stf-worker
INSTALL_MODULES := $(IMAGE_MOD) $(VDB_MOD)
INSTALL_SCRIPTS := $(wildcard scripts/local-farm.sh scripts/workers-ssh.sh scripts/workers.sbatch \
                   scripts/blender/stf_export.py)
I_BIN   := $(DESTDIR)$(PREFIX)/bin
I_LIB   := $(DESTDIR)$(PREFIX)/lib/spacetime-farm
I_SHARE := $(DESTDIR)$(PREFIX)/share/spacetime-farm
I_MAN   := $(DESTDIR)$(PREFIX)/share/man/man1
INSTALLED := $(INSTALL_PROGS:%=$(I_BIN)/%) $(patsubst $(BIN)/%,$(I_LIB)/%,$(INSTALL_MODULES)) \
             $(patsubst scripts/%,$(I_SHARE)/%,$(INSTALL_SCRIPTS)) $(MAN_PROGS:%=$(I_MAN)/%.1)
install: all
	$(Q)install -d $(I_BIN) $(I_LIB) $(I_SHARE) $(I_MAN)
	$(Q)install -m 0755 $(INSTALL_PROGS:%=$(BIN)/%) $(I_BIN)/
	$(Q)install -m 0644 $(INSTALL_MODULES) $(I_LIB)/
	$(Q)for f in $(INSTALL_SCRIPTS); do \
	  mode=0644; [ -x $$f ] && mode=0755; \
	  install -D -m $$mode $$f $(I_SHARE)/$${f#scripts/} || exit 1; \
	done
	$(Q)install -m 0644 $(MANS) $(I_MAN)/
	@echo "installed under $(DESTDIR)$(PREFIX): $(words $(INSTALLED)) files"
uninstall:
	$(Q)rm -f $(INSTALLED)
	$(Q)for d in $(I_SHARE)/blender $(I_SHARE) $(I_LIB); do [ ! -d $$d ] || rmdir --ignore-fail-on-non-empty $$d; done
	@echo "removed from $(DESTDIR)$(PREFIX): $(words $(INSTALLED)) files"

clean:
	rm -rf build bin

-include $(shell find build -name '*.d' 2>/dev/null)
