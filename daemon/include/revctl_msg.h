/* revctl wire format for C and C++ controllers and clients.
 *
 * The same layout as src/msg.rs (#[repr(C)]); tests/stream_c_header.rs
 * compiles this header and compares every field's offset and size.
 * iceoryx2 type names: "revctl::JointState", "revctl::Hypothesis",
 * "revctl::StatusRequest", "revctl::Status", "revctl::DescriptionRequest",
 * "revctl::Description"; service names in config/daemon.toml (default
 * "revctl/joint_state", "revctl/hypothesis", "revctl/status",
 * "revctl/description"). A controller publishes a JointState per control
 * step, then notifies the event service of the same name as the pub/sub
 * service.
 *
 * Times are CLOCK_MONOTONIC nanoseconds. layout_hash is FNV-1a 64 of the
 * robot's coordinate names in model order joined by '\n' (see
 * revctl_fnv1a64 below; `revctld --print-layout` lists the names). Task
 * indices in Hypothesis.active index the daemon's task pool, whose hash is
 * pool_hash; the daemon's Description (request-response) names them.
 */
#ifndef REVCTL_MSG_H
#define REVCTL_MSG_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Capacity of q and v: every robot of example-robot-data fits (tiago_dual: nq 108). */
#define REVCTL_MAX_NQ 128
#define REVCTL_MAX_ACTIVE 16
/* JointState.flags bit 0: v holds valid velocities. */
#define REVCTL_FLAG_VELOCITIES 1u
/* revctl_Hypothesis.flags: window restarted at a task switch; previous hypothesis held */
#define REVCTL_HYPOTHESIS_SWITCHED 1u
#define REVCTL_HYPOTHESIS_HELD 2u
#define REVCTL_HYPOTHESIS_MEASURED 4u
/* StatusRequest.kind */
#define REVCTL_REQUEST_STATUS 0u
/* Description: name fields (NUL-padded UTF-8), task capacity, request kind, flags */
#define REVCTL_NAME_LEN 64
#define REVCTL_KIND_LEN 16
#define REVCTL_MAX_TASKS 64
#define REVCTL_REQUEST_DESCRIPTION 0u
#define REVCTL_DESCRIPTION_FREE_FLYER 1u

typedef struct revctl_JointState {
    uint64_t seq;         /* +1 per sample; going back = controller restarted */
    uint64_t stamp_ns;    /* CLOCK_MONOTONIC */
    uint64_t layout_hash; /* FNV-1a 64 of the coordinate names */
    uint32_t nq;          /* valid coordinates in q */
    uint32_t flags;       /* REVCTL_FLAG_VELOCITIES */
    double q[REVCTL_MAX_NQ]; /* free-flyer [x y z qx qy qz qw], then joints */
    double v[REVCTL_MAX_NQ]; /* nv velocities if flags & REVCTL_FLAG_VELOCITIES */
} revctl_JointState;

typedef struct revctl_Hypothesis {
    uint64_t seq;
    uint64_t stamp_ns;        /* newest sample used */
    uint64_t window_start_ns;
    uint64_t window_end_ns;
    uint64_t layout_hash;
    uint64_t pool_hash;
    uint32_t n_active;        /* valid entries of active, residues, gains */
    uint32_t flags;           /* REVCTL_HYPOTHESIS_SWITCHED | _HELD | _MEASURED */
    uint8_t active[REVCTL_MAX_ACTIVE]; /* pool indices, selection order */
    double residues[REVCTL_MAX_ACTIVE];
    double gains[REVCTL_MAX_ACTIVE];
    double norm_initial;
    double norm_final;
    double norms_after[REVCTL_MAX_ACTIVE]; /* n_norms valid */
    uint32_t samples;
    uint32_t n_norms;
    uint64_t accepted;
    uint64_t rejected;
    uint64_t dropped;
} revctl_Hypothesis;

typedef struct revctl_StatusRequest {
    uint32_t kind; /* REVCTL_REQUEST_STATUS */
    uint32_t reserved;
} revctl_StatusRequest;

typedef struct revctl_Status {
    uint64_t up_since_ns;      /* CLOCK_MONOTONIC */
    uint64_t up_since_unix_ns; /* CLOCK_REALTIME */
    uint64_t now_ns;           /* CLOCK_MONOTONIC */
    uint32_t pid;
    uint32_t hop;
    uint64_t layout_hash;
    uint64_t pool_hash;
    uint64_t accepted;
    uint64_t rejected_nan;
    uint64_t rejected_nq;
    uint64_t rejected_layout;
    uint64_t rejected_time;
    uint64_t rejected_other;
    uint64_t dropped;
    uint64_t filled;           /* free slots of stamp steps over 1.5 periods, interpolated */
    uint64_t sessions;
    uint64_t hypotheses;
    uint64_t last_sample_ns;
    double window_s;
    double rate_hz;
    double latency_p50_us; /* hypothesis publish time - newest sample stamp */
    double latency_p99_us;
    double latency_max_us;
    double hop_p50_us;     /* processing time per hypothesis: pushes + selection */
    double hop_p99_us;
    uint32_t latency_count;
    uint32_t n_active;
    uint8_t active[REVCTL_MAX_ACTIVE];
} revctl_Status;

typedef struct revctl_DescriptionRequest {
    uint32_t kind; /* REVCTL_REQUEST_DESCRIPTION */
    uint32_t reserved;
} revctl_DescriptionRequest;

typedef struct revctl_Description {
    uint64_t layout_hash; /* revctl_fnv1a64 of coordinates joined by '\n' */
    uint64_t pool_hash;   /* what Hypothesis.active indexes */
    uint32_t nq;          /* valid entries of coordinates */
    uint32_t nv;
    uint32_t n_tasks;     /* valid entries of tasks, kinds, dims */
    uint32_t flags;       /* REVCTL_DESCRIPTION_FREE_FLYER */
    char robot[REVCTL_NAME_LEN];
    char pool[REVCTL_NAME_LEN];
    char contact[REVCTL_NAME_LEN]; /* frame holding the free-flyer */
    char coordinates[REVCTL_MAX_NQ][REVCTL_NAME_LEN]; /* JointState.q order */
    char tasks[REVCTL_MAX_TASKS][REVCTL_NAME_LEN];    /* pool order */
    char kinds[REVCTL_MAX_TASKS][REVCTL_KIND_LEN];
    uint32_t dims[REVCTL_MAX_TASKS];
} revctl_Description;

/* FNV-1a 64 of n bytes: the layout hash is
 * revctl_fnv1a64("root.x\nroot.y\n...\nlast_joint", len). */
static inline uint64_t revctl_fnv1a64(const char *bytes, size_t n) {
    uint64_t h = 0xcbf29ce484222325ull;
    for (size_t i = 0; i < n; ++i) {
        h ^= (uint8_t)bytes[i];
        h *= 0x00000100000001b3ull;
    }
    return h;
}

#ifdef __cplusplus
}
#endif

#endif /* REVCTL_MSG_H */
