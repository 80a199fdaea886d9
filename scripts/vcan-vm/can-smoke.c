/*
 * Smoke test for scripts/vcan-vm-test: raw SocketCAN on a vcan interface.
 *
 *   can-smoke [IFACE]                 loopback self-test: a classic frame, then (if the
 *                                     interface has mtu 72) a CAN FD frame; exits 0 on success
 *   can-smoke responder IFACE N       "emulated drive": answers N requests 0x600+node with
 *                                     0x580+node (data byte 0 incremented), then exits 0
 *   can-smoke master IFACE N          "CAN master": sends N requests and checks each answer
 *   can-smoke exit N                  exits with status N (to test status propagation)
 *
 * IFACE defaults to $LOCH_VCAN_IFACE, else vcan0. If $CAN_SMOKE_READY names a file, the
 * responder creates it once its socket is bound (for scripts that start it in the background).
 * Build: gcc -O2 -Wall -o can-smoke can-smoke.c  (add -static where libc.a is installed)
 */
#include <errno.h>
#include <net/if.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/raw.h>

#define REQ_BASE 0x600
#define RSP_BASE 0x580
#define NODE 0x21

static const char *prog = "can-smoke";

static void die(const char *what)
{
    fprintf(stderr, "%s: %s: %s\n", prog, what, strerror(errno));
    exit(1);
}

static void fail(const char *msg)
{
    fprintf(stderr, "%s: FAIL: %s\n", prog, msg);
    exit(1);
}

static int open_bound(const char *ifname, int recv_own, int fd_frames, int timeout_ms, int *mtu)
{
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0)
        die("socket(PF_CAN, SOCK_RAW, CAN_RAW)");

    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", ifname);
    if (ioctl(s, SIOCGIFINDEX, &ifr) < 0)
        die(ifname);
    int ifindex = ifr.ifr_ifindex;
    if (mtu) {
        if (ioctl(s, SIOCGIFMTU, &ifr) < 0)
            die("SIOCGIFMTU");
        *mtu = ifr.ifr_mtu;
    }

    if (recv_own && setsockopt(s, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &recv_own, sizeof recv_own) < 0)
        die("CAN_RAW_RECV_OWN_MSGS");
    if (fd_frames && setsockopt(s, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &fd_frames, sizeof fd_frames) < 0)
        die("CAN_RAW_FD_FRAMES");

    struct timeval tv = { .tv_sec = timeout_ms / 1000, .tv_usec = (timeout_ms % 1000) * 1000 };
    if (setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv) < 0)
        die("SO_RCVTIMEO");

    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifindex;
    if (bind(s, (struct sockaddr *)&addr, sizeof addr) < 0)
        die("bind");
    return s;
}

/* Reads one frame (classic or FD); returns its size (CAN_MTU or CANFD_MTU). */
static ssize_t recv_frame(int s, struct canfd_frame *f, const char *what)
{
    ssize_t n = read(s, f, sizeof *f);
    if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK) {
            fprintf(stderr, "%s: FAIL: timed out waiting for %s\n", prog, what);
            exit(1);
        }
        die("read");
    }
    if (n != CAN_MTU && n != CANFD_MTU) {
        fprintf(stderr, "%s: FAIL: odd frame size %zd\n", prog, n);
        exit(1);
    }
    return n;
}

static int self_test(const char *ifname)
{
    int mtu = 0;
    /* tx: sends and (RECV_OWN_MSGS) sees its own frames; rx: a second socket on the bus. */
    int tx = open_bound(ifname, 1, 1, 2000, &mtu);
    int rx = open_bound(ifname, 0, 1, 2000, NULL);
    printf("%s: bound %s (mtu %d)\n", prog, ifname, mtu);

    struct can_frame cf;
    memset(&cf, 0, sizeof cf);
    cf.can_id = 0x123;
    cf.can_dlc = 8;
    for (int i = 0; i < 8; i++)
        cf.data[i] = (unsigned char)(0xa0 + i);
    if (write(tx, &cf, sizeof cf) != (ssize_t)sizeof cf)
        die("write classic frame");

    struct canfd_frame got;
    for (int k = 0; k < 2; k++) {
        int s = k == 0 ? tx : rx;
        memset(&got, 0, sizeof got);
        ssize_t n = recv_frame(s, &got, "the classic frame");
        if (n != CAN_MTU || got.can_id != cf.can_id || got.len != 8 || memcmp(got.data, cf.data, 8) != 0)
            fail("classic frame came back different");
    }
    printf("%s: classic frame 0x123 [8] sent and received (own socket and second socket)\n", prog);

    if (mtu != CANFD_MTU) {
        printf("%s: CAN FD skipped: %s has mtu %d, not %d\n", prog, ifname, mtu, (int)CANFD_MTU);
    } else {
        struct canfd_frame ff;
        memset(&ff, 0, sizeof ff);
        ff.can_id = 0x1abcdef0 | CAN_EFF_FLAG;
        ff.len = 64;
        ff.flags = CANFD_BRS;
        for (int i = 0; i < 64; i++)
            ff.data[i] = (unsigned char)(i * 3 + 1);
        if (write(tx, &ff, sizeof ff) != (ssize_t)sizeof ff)
            die("write CAN FD frame");
        for (int k = 0; k < 2; k++) {
            int s = k == 0 ? tx : rx;
            memset(&got, 0, sizeof got);
            ssize_t n = recv_frame(s, &got, "the CAN FD frame");
            if (n != CANFD_MTU || got.can_id != ff.can_id || got.len != 64 ||
                memcmp(got.data, ff.data, 64) != 0)
                fail("CAN FD frame came back different");
            if (!(got.flags & CANFD_BRS))
                fail("CAN FD frame lost its BRS flag");
        }
        printf("%s: CAN FD frame 0x1abcdef0 [64] BRS sent and received\n", prog);
    }
    close(tx);
    close(rx);
    printf("%s: OK\n", prog);
    return 0;
}

static int responder(const char *ifname, int count)
{
    int s = open_bound(ifname, 0, 0, 10000, NULL);
    struct can_filter flt = { .can_id = REQ_BASE + NODE, .can_mask = CAN_SFF_MASK | CAN_EFF_FLAG };
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, &flt, sizeof flt) < 0)
        die("CAN_RAW_FILTER");
    const char *ready = getenv("CAN_SMOKE_READY");
    if (ready && *ready) {
        FILE *f = fopen(ready, "w");
        if (!f)
            die(ready);
        fclose(f);
    }
    for (int i = 0; i < count; i++) {
        struct canfd_frame req;
        recv_frame(s, &req, "a request");
        struct can_frame rsp;
        memset(&rsp, 0, sizeof rsp);
        rsp.can_id = RSP_BASE + NODE;
        rsp.can_dlc = req.len;
        memcpy(rsp.data, req.data, req.len > 8 ? 8 : req.len);
        rsp.data[0]++;
        if (write(s, &rsp, sizeof rsp) != (ssize_t)sizeof rsp)
            die("write response");
    }
    printf("%s responder: answered %d requests on %s\n", prog, count, ifname);
    return 0;
}

static int master(const char *ifname, int count)
{
    int s = open_bound(ifname, 0, 0, 2000, NULL);
    struct can_filter flt = { .can_id = RSP_BASE + NODE, .can_mask = CAN_SFF_MASK | CAN_EFF_FLAG };
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, &flt, sizeof flt) < 0)
        die("CAN_RAW_FILTER");
    for (int i = 0; i < count; i++) {
        struct can_frame req;
        memset(&req, 0, sizeof req);
        req.can_id = REQ_BASE + NODE;
        req.can_dlc = 8;
        req.data[0] = (unsigned char)i;
        req.data[1] = 0x40;
        req.data[7] = 0x5a;
        if (write(s, &req, sizeof req) != (ssize_t)sizeof req)
            die("write request");
        struct canfd_frame rsp;
        recv_frame(s, &rsp, "an answer");
        if (rsp.can_id != RSP_BASE + NODE || rsp.len != 8 || rsp.data[0] != (unsigned char)(i + 1) ||
            rsp.data[1] != 0x40 || rsp.data[7] != 0x5a)
            fail("wrong answer");
    }
    printf("%s master: %d request/answer round trips on %s OK\n", prog, count, ifname);
    return 0;
}

int main(int argc, char **argv)
{
    const char *env_if = getenv("LOCH_VCAN_IFACE");
    const char *def_if = env_if && *env_if ? env_if : "vcan0";
    setvbuf(stdout, NULL, _IOLBF, 0);

    if (argc >= 2 && strcmp(argv[1], "exit") == 0)
        return argc >= 3 ? atoi(argv[2]) : 1;
    if (argc >= 2 && strcmp(argv[1], "responder") == 0)
        return responder(argc >= 3 ? argv[2] : def_if, argc >= 4 ? atoi(argv[3]) : 10);
    if (argc >= 2 && strcmp(argv[1], "master") == 0)
        return master(argc >= 3 ? argv[2] : def_if, argc >= 4 ? atoi(argv[3]) : 10);
    if (argc >= 2 && argv[1][0] == '-') {
        fprintf(stderr, "usage: %s [IFACE] | responder IFACE N | master IFACE N | exit N\n", prog);
        return 2;
    }
    return self_test(argc >= 2 ? argv[1] : def_if);
}
