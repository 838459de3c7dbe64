/*
 * TCG plugin for qemu-user (QEMU 7.2, plugin API version 1): counts the guest instructions
 * executed between marker system calls, so that one firmware tick can be measured in ARM
 * instructions without the interpreter's start-up.
 *
 * The guest marks a window with umask(MARK_BEGIN) ... umask(MARK_END) (the low 9 bits of both
 * are 022, so the process umask is unchanged in effect). At exit the plugin prints one line:
 *   mcr-insn-window: n=<windows> counts=<c1>,<c2>,...
 * Counting is per translation block (inline add of the block's instruction count when the
 * block starts), the method of QEMU's own contrib "insn"/"bb" plugins.
 *
 * The plugin API is declared here (the few functions used, as documented for QEMU 7.2)
 * because Debian ships qemu-plugin.h in no binary package.
 * Build: gcc -shared -fPIC -O2 -o qemu_insn_window.so qemu_insn_window.c
 */
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef uint64_t qemu_plugin_id_t;
struct qemu_plugin_tb;
typedef struct qemu_info_t qemu_info_t;
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb *tb);
typedef void (*qemu_plugin_vcpu_syscall_cb_t)(qemu_plugin_id_t id, unsigned int vcpu_index,
                                              int64_t num, uint64_t a1, uint64_t a2,
                                              uint64_t a3, uint64_t a4, uint64_t a5,
                                              uint64_t a6, uint64_t a7, uint64_t a8);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void *userdata);

extern void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id,
                                                  qemu_plugin_vcpu_tb_trans_cb_t cb);
extern size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *tb);
extern void qemu_plugin_register_vcpu_tb_exec_inline(struct qemu_plugin_tb *tb,
                                                     enum qemu_plugin_op op, void *ptr,
                                                     uint64_t imm);
extern void qemu_plugin_register_vcpu_syscall_cb(qemu_plugin_id_t id,
                                                 qemu_plugin_vcpu_syscall_cb_t cb);
extern void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb,
                                           void *userdata);
extern void qemu_plugin_outs(const char *string);

__attribute__((visibility("default"))) int qemu_plugin_version = 1;

#define ARM_NR_UMASK 60 /* arm EABI; "nr=95" for x86_64 guests */
#define MARK_BEGIN 0x4d430012u
#define MARK_END 0x4d450012u
#define MAX_WINDOWS 200000

static int64_t umask_nr = ARM_NR_UMASK;
static uint64_t insn_count;
static uint64_t window_start;
static int in_window;
static size_t n_windows;
static uint64_t windows[MAX_WINDOWS];

static void tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    qemu_plugin_register_vcpu_tb_exec_inline(tb, QEMU_PLUGIN_INLINE_ADD_U64, &insn_count,
                                             qemu_plugin_tb_n_insns(tb));
}

static void on_syscall(qemu_plugin_id_t id, unsigned int vcpu, int64_t num, uint64_t a1,
                       uint64_t a2, uint64_t a3, uint64_t a4, uint64_t a5, uint64_t a6,
                       uint64_t a7, uint64_t a8)
{
    (void)id; (void)vcpu; (void)a2; (void)a3; (void)a4; (void)a5; (void)a6; (void)a7; (void)a8;
    if (num != umask_nr)
        return;
    uint32_t mark = (uint32_t)a1;
    if (mark == MARK_BEGIN) {
        window_start = insn_count;
        in_window = 1;
    } else if (mark == MARK_END && in_window) {
        if (n_windows < MAX_WINDOWS)
            windows[n_windows++] = insn_count - window_start;
        in_window = 0;
    }
}

static void at_exit(qemu_plugin_id_t id, void *userdata)
{
    (void)id; (void)userdata;
    size_t cap = 64 + n_windows * 21;
    char *out = malloc(cap);
    if (!out)
        return;
    size_t len = (size_t)snprintf(out, cap, "mcr-insn-window: n=%zu total=%llu counts=",
                                  n_windows, (unsigned long long)insn_count);
    for (size_t i = 0; i < n_windows && len < cap; i++)
        len += (size_t)snprintf(out + len, cap - len, i ? ",%llu" : "%llu",
                                (unsigned long long)windows[i]);
    if (len < cap - 1) {
        out[len++] = '\n';
        out[len] = 0;
    }
    qemu_plugin_outs(out);
    free(out);
}

__attribute__((visibility("default"))) int qemu_plugin_install(qemu_plugin_id_t id,
                                                               const qemu_info_t *info,
                                                               int argc, char **argv)
{
    (void)info;
    for (int i = 0; i < argc; i++)
        if (strncmp(argv[i], "nr=", 3) == 0)
            umask_nr = strtoll(argv[i] + 3, NULL, 10);
    qemu_plugin_register_vcpu_tb_trans_cb(id, tb_trans);
    qemu_plugin_register_vcpu_syscall_cb(id, on_syscall);
    qemu_plugin_register_atexit_cb(id, at_exit, NULL);
    return 0;
}
