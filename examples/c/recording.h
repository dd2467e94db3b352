/* Reading what a C controller publishes, with only the C standard library
 * and revctl_msg.h: the daemon's layout (the output of `revctld
 * --print-layout`: `#` comment lines, then one coordinate name per line)
 * and a recording in revctl's CSV format (`#` comments, a header `t,NAME,...`,
 * one row per sample), its columns matched to the layout by name.
 * Header-only; tests/c_example.rs compiles it and checks what it fills in
 * against the Rust side. */
#ifndef REVCTL_EXAMPLE_RECORDING_H
#define REVCTL_EXAMPLE_RECORDING_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "revctl_msg.h"

#define REVCTL_LINE_MAX 65536

typedef struct revctl_layout {
    char names[REVCTL_MAX_NQ][REVCTL_NAME_LEN];
    uint32_t nq;
    uint64_t hash; /* revctl_fnv1a64 of the names joined by '\n' */
} revctl_layout;

typedef struct revctl_recording {
    FILE *file;
    int column[REVCTL_MAX_NQ]; /* per layout coordinate: its CSV column */
    int columns;
    char line[REVCTL_LINE_MAX];
} revctl_recording;

static inline void revctl_chomp(char *s) { s[strcspn(s, "\r\n")] = '\0'; }

/* 0, or -1 with a message on stderr. */
static inline int revctl_read_layout(const char *path, revctl_layout *l) {
    FILE *f = fopen(path, "r");
    char line[256], joined[REVCTL_MAX_NQ * REVCTL_NAME_LEN];
    size_t n = 0;
    if (f == NULL) { perror(path); return -1; }
    l->nq = 0;
    while (fgets(line, sizeof line, f) != NULL) {
        revctl_chomp(line);
        if (line[0] == '#' || line[0] == '\0') continue;
        if (l->nq == REVCTL_MAX_NQ || strlen(line) >= REVCTL_NAME_LEN) {
            fprintf(stderr, "%s: more than %d coordinates, or a name too long\n", path, REVCTL_MAX_NQ);
            fclose(f);
            return -1;
        }
        strcpy(l->names[l->nq], line);
        n += (size_t)sprintf(joined + n, "%s%s", l->nq ? "\n" : "", line);
        l->nq++;
    }
    fclose(f);
    l->hash = revctl_fnv1a64(joined, n);
    return 0;
}

/* Opens a recording and maps its columns onto the layout; 0, or -1 naming
 * the first missing coordinate. */
static inline int revctl_recording_open(const char *path, const revctl_layout *l, revctl_recording *r) {
    char *names[1024];
    r->file = fopen(path, "r");
    if (r->file == NULL) { perror(path); return -1; }
    do {
        if (fgets(r->line, sizeof r->line, r->file) == NULL) {
            fprintf(stderr, "%s: no CSV header\n", path);
            return -1;
        }
    } while (r->line[0] == '#');
    revctl_chomp(r->line);
    r->columns = 0;
    for (char *tok = strtok(r->line, ","); tok != NULL && r->columns < 1024; tok = strtok(NULL, ",")) names[r->columns++] = tok;
    for (uint32_t i = 0; i < l->nq; ++i) {
        r->column[i] = -1;
        for (int c = 1; c < r->columns; ++c)
            if (strcmp(names[c], l->names[i]) == 0) r->column[i] = c;
        if (r->column[i] < 0) {
            fprintf(stderr, "%s: no column for the daemon's coordinate '%s'\n", path, l->names[i]);
            return -1;
        }
    }
    return 0;
}

/* The next row into `t` (s) and `js->q`, `js->nq`, `js->layout_hash` (the
 * caller sets seq and stamp_ns); 1, or 0 at the end, -1 on a bad row. */
static inline int revctl_recording_next(revctl_recording *r, const revctl_layout *l, double *t, revctl_JointState *js) {
    double row[REVCTL_MAX_NQ * 4 + 1];
    int c = 0;
    if (fgets(r->line, sizeof r->line, r->file) == NULL) return 0;
    for (char *tok = strtok(r->line, ","); tok != NULL && c < (int)(sizeof row / sizeof row[0]); tok = strtok(NULL, ","))
        row[c++] = strtod(tok, NULL);
    if (c != r->columns) return -1;
    *t = row[0];
    js->layout_hash = l->hash;
    js->nq = l->nq;
    js->flags = 0;
    for (uint32_t i = 0; i < l->nq; ++i) js->q[i] = row[r->column[i]];
    return 1;
}

#endif /* REVCTL_EXAMPLE_RECORDING_H */
