# Guest-side script (busybox sh) for scripts/vcan-vm-test --script: two processes on one bus,
# the way the project runs a CAN master against an emulated drive.
#   scripts/vcan-vm-test --bin can-smoke --script scripts/vcan-vm/two-process.sh [IFACE [N]]
# The exit status is the master's, or the responder's if the master passed but it failed.
iface="${1:-vcan0}"
n="${2:-20}"
ready=/tmp/responder.ready

CAN_SMOKE_READY="$ready" can-smoke responder "$iface" "$n" &
responder=$!

# Start the master only once the responder's socket is bound.
i=0
while [ ! -e "$ready" ]; do
    i=$((i + 1))
    if [ "$i" -gt 500 ] || ! kill -0 "$responder" 2>/dev/null; then
        echo "two-process: the responder did not start" >&2
        exit 1
    fi
    sleep 0.01
done

can-smoke master "$iface" "$n"
master_rc=$?
wait "$responder"
responder_rc=$?
echo "two-process: master exit $master_rc, responder exit $responder_rc"
[ "$master_rc" -ne 0 ] && exit "$master_rc"
exit "$responder_rc"
