/* A robot controller in C: publishes a recording (revctl's CSV format) into
 * revctld as revctl_JointState samples at the recorded timing, stamped with
 * CLOCK_MONOTONIC when sent, with iceoryx2's C bindings (0.10, the version of
 * the Rust crate). The layout is the output of `revctld --print-layout`.
 *
 *   revctld --print-layout > layout.txt
 *   ./revctl_controller layout.txt motion.csv [revctl/joint_state]
 *
 * Build: see README.md (not built in this repository's CI). */
#define _POSIX_C_SOURCE 200809L
#include <stdalign.h>
#include <time.h>

#include "iox2/iceoryx2.h"
#include "recording.h"

static uint64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

int main(int argc, char **argv) {
    revctl_layout layout;
    revctl_recording rec;
    const char *service = argc > 3 ? argv[3] : "revctl/joint_state";
    if (argc < 3 || revctl_read_layout(argv[1], &layout) != 0 || revctl_recording_open(argv[2], &layout, &rec) != 0) {
        fprintf(stderr, "usage: %s LAYOUT RECORDING [SERVICE]\n", argv[0]);
        return 2;
    }
    iox2_set_log_level_from_env_or(iox2_log_level_e_ERROR);
    iox2_node_h node = NULL;
    iox2_service_name_h name = NULL;
    iox2_port_factory_pub_sub_h pubsub = NULL;
    iox2_port_factory_event_h event = NULL;
    iox2_publisher_h publisher = NULL;
    iox2_notifier_h notifier = NULL;
    if (iox2_node_builder_create(iox2_node_builder_new(NULL), NULL, iox2_service_type_e_IPC, &node) != IOX2_OK
        || iox2_service_name_new(NULL, service, strlen(service), &name) != IOX2_OK) {
        fprintf(stderr, "cannot create the node or the service name '%s'\n", service);
        return 1;
    }
    iox2_service_builder_pub_sub_h ps = iox2_service_builder_pub_sub(
        iox2_node_service_builder(&node, NULL, iox2_cast_service_name_ptr(name)));
    const char *type = "revctl::JointState";
    if (iox2_service_builder_pub_sub_set_payload_type_details(&ps, iox2_type_variant_e_FIXED_SIZE, type, strlen(type),
                                                              sizeof(revctl_JointState), alignof(revctl_JointState)) != IOX2_OK
        || iox2_service_builder_pub_sub_open(ps, NULL, &pubsub) != IOX2_OK
        || iox2_port_factory_publisher_builder_create(iox2_port_factory_pub_sub_publisher_builder(&pubsub, NULL), NULL, &publisher) != IOX2_OK
        || iox2_service_builder_event_open(iox2_service_builder_event(iox2_node_service_builder(&node, NULL, iox2_cast_service_name_ptr(name))), NULL, &event) != IOX2_OK
        || iox2_port_factory_notifier_builder_create(iox2_port_factory_event_notifier_builder(&event, NULL), NULL, &notifier) != IOX2_OK) {
        fprintf(stderr, "cannot open '%s' (is revctld running?)\n", service);
        return 1;
    }

    revctl_JointState js;
    double t, t0 = 0.0;
    uint64_t start = now_ns(), seq = 0;
    int more;
    while ((more = revctl_recording_next(&rec, &layout, &t, &js)) == 1) {
        if (seq == 0) t0 = t;
        uint64_t due = start + (uint64_t)((t - t0) * 1e9), now = now_ns();
        uint64_t wait = due > now ? due - now : 0;
        if (iox2_node_wait(&node, wait / 1000000000u, (uint32_t)(wait % 1000000000u)) != IOX2_OK) break; /* a signal */
        iox2_sample_mut_h sample = NULL;
        revctl_JointState *payload = NULL;
        if (iox2_publisher_loan_slice_uninit(&publisher, NULL, &sample, 1) != IOX2_OK) break;
        iox2_sample_mut_payload_mut(&sample, (void **)&payload, NULL);
        js.seq = seq++;
        js.stamp_ns = now_ns(); /* the real clock, at send time */
        *payload = js;
        if (iox2_sample_mut_send(sample, NULL) != IOX2_OK || iox2_notifier_notify(&notifier, NULL) != IOX2_OK) break;
    }
    printf("published %llu samples of %u coordinates on %s\n", (unsigned long long)seq, layout.nq, service);
    iox2_notifier_drop(notifier);
    iox2_port_factory_event_drop(event);
    iox2_publisher_drop(publisher);
    iox2_port_factory_pub_sub_drop(pubsub);
    iox2_service_name_drop(name);
    iox2_node_drop(node);
    return more < 0 ? 1 : 0;
}
