# Makefile: builds bin/stf, bin/stf-master, bin/stf-worker, the tests and the benchmarks.
# `make deps` installs the Debian packages; `make test`, `make demo`, `make bench`, `make study`.
# SANITIZE=address,undefined builds everything with those sanitizers (in a separate build dir).

CC      ?= cc
CXX     ?= c++
SANITIZE ?=
V       ?= 0
OPT     ?= -O2

comma := ,
ifeq ($(SANITIZE),)
BUILD   := build/release
else
BUILD   := build/san-$(subst $(comma),-,$(SANITIZE))
endif
BIN     := bin

WARN    := -Wall -Wextra -Wshadow -Wmissing-prototypes -Wstrict-prototypes -Wvla
CFLAGS  := -std=c17 -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE $(OPT) -g $(WARN) -iquote common -iquote worker -iquote master -iquote protocol -MMD -MP
CXXFLAGS:= -std=c++17 $(OPT) -g -Wall -Wextra -iquote common -MMD -MP
LDLIBS  := -lOpenImageIO -lOpenImageIO_Util -lzmq -linih -lm -lpthread
ifneq ($(SANITIZE),)
CFLAGS  += -fsanitize=$(SANITIZE) -fno-omit-frame-pointer -fno-sanitize-recover=undefined
CXXFLAGS+= -fsanitize=$(SANITIZE) -fno-omit-frame-pointer
LDFLAGS += -fsanitize=$(SANITIZE)
endif

ifeq ($(V),0)
Q := @
else
Q :=
endif

# Library sources: everything under the four module folders except the programs' mains.
LIB_C   := $(filter-out %_main.c,$(wildcard common/*.c protocol/*.c master/*.c worker/*.c))
LIB_CXX := $(wildcard common/*.cpp)
LIB_OBJ := $(LIB_C:%.c=$(BUILD)/%.o) $(LIB_CXX:%.cpp=$(BUILD)/%.o)
LIB     := $(BUILD)/libstf.a

# master/stf_main.c -> bin/stf, master/stf_master_main.c -> bin/stf-master, and so on.
MAINS   := $(wildcard master/*_main.c worker/*_main.c)
PROGS   := $(foreach m,$(MAINS),$(BIN)/$(subst _,-,$(patsubst %_main.c,%,$(notdir $(m)))))
TESTS_C := $(wildcard tests/test_*.c)
TESTS   := $(TESTS_C:tests/%.c=$(BUILD)/tests/%)
BENCHES := $(patsubst tests/%.c,$(BUILD)/tests/%,$(wildcard tests/bench_*.c)) \
           $(patsubst tests/%.cpp,$(BUILD)/tests/%,$(wildcard tests/bench_*.cpp))

DEB_PKGS := build-essential pkg-config libopenimageio-dev openimageio-tools libinih-dev \
            libcmocka-dev libzmq3-dev gnuplot-nox libnanoflann-dev python3 bsdextrautils

.PHONY: all deps test demo bench study clean
all: $(PROGS)

# The flags file makes every object rebuild when the compiler flags change.
FLAGS_FILE := $(BUILD)/.flags
$(shell mkdir -p $(BUILD) && echo '$(CC) $(CFLAGS) $(CXXFLAGS) $(LDFLAGS)' | cmp -s - $(FLAGS_FILE) || echo '$(CC) $(CFLAGS) $(CXXFLAGS) $(LDFLAGS)' > $(FLAGS_FILE))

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

$(LIB): $(LIB_OBJ)
	$(Q)rm -f $@ && ar rcs $@ $^

# Each program links its main object with the library.
define prog_rule
$(BIN)/$(subst _,-,$(patsubst %_main.c,%,$(notdir $(1)))): $(BUILD)/$(1:.c=.o) $(LIB) $(BIN_STAMP)
	@mkdir -p $(BIN)
	@[ "$(V)" = 0 ] && echo "  LINK  $$@" || true
	$(Q)$(CXX) $(LDFLAGS) $(BUILD)/$(1:.c=.o) $(LIB) $(LDLIBS) -o $$@
endef
$(foreach m,$(MAINS),$(eval $(call prog_rule,$(m))))

$(BUILD)/tests/%: $(BUILD)/tests/%.o $(LIB)
	@[ "$(V)" = 0 ] && echo "  LINK  $@" || true
	$(Q)$(CXX) $(LDFLAGS) $^ $(LDLIBS) -lcmocka -o $@

# Bench programs include worker/ headers (not -Imaster: master/sched.h would shadow <sched.h>).
$(BUILD)/tests/bench_%.o: CXXFLAGS += -iquote worker

$(BUILD)/tests/bench_%: $(BUILD)/tests/bench_%.o $(LIB)
	$(Q)$(CXX) $(LDFLAGS) $^ $(LDLIBS) -o $@

# Missing Debian packages are installed non-interactively (root, or via sudo when available).
deps:
	@missing=$$(for p in $(DEB_PKGS); do dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q 'ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "make deps: installing $$missing"; \
	  SUDO=; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  $$SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -q && \
	  $$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q $$missing; \
	fi

test: deps
	$(Q)$(MAKE) --no-print-directory all tests-build
	$(Q)BUILD=$(BUILD) tests/run.sh

tests-build: $(TESTS) $(PROGS)

bench: deps
	$(Q)$(MAKE) --no-print-directory all $(BENCHES)
	$(Q)BUILD=$(BUILD) scripts/bench.sh

demo: deps
	$(Q)$(MAKE) --no-print-directory all
	$(Q)scripts/demo.sh

study: deps
	$(Q)$(MAKE) --no-print-directory all
	$(Q)scripts/study.sh

clean:
	rm -rf build bin

-include $(shell find build -name '*.d' 2>/dev/null)
