//! The CAN bridge on a real SocketCAN bus: a QEMU (TCG) VM with Debian's kernel and vcan
//! modules boots a busybox initramfs that runs `twin run --no-ros --can vcan0 --record bag`
//! with candump/cansend/cangen/canplayer (can-utils) and the `plc_controller` example as
//! peers. The twin's frames are decoded on the host with cantools
//! (`tests/vm/decode_candump.py`); the bag recorded in the VM comes out on the console
//! (tar, gzip, base64) and is read with the bag reader and the Python readers
//! (`tests/python/bags/check_bag.py`: rosbags and mcap-ros2-support).
//!
//! Address claim (ISO 11783-5): a Request for Address Claimed is answered; a competing claim
//! with a lower NAME moves the twin from 0x80 to 0x82 (0x81 is the PLC's, heard before), a
//! higher one for 0x82 is refused, and the status frames follow the claimed address.
//!
//! Needs (Debian): qemu-system-x86 busybox-static can-utils xz-utils, apt lists (apt-get
//! update; the kernel .deb is downloaded, not installed), python3 with cantools, rosbags,
//! mcap and mcap-ros2-support, and the release binaries: `cargo build --release -p twin_node
//! --bins` (found in `$CARGO_TARGET_DIR/release` or `target/release`, or set TWIN_BIN /
//! PLC_CONTROLLER_BIN). VM files are cached in `<target>/can-vm`.

use msgs::can::{self, j1939, SpeedCommand, VibrationCommand};
use msgs::can_msgs::Frame;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::process::Command;

use integration_tests::{binary, target_dir, workspace as root};

fn require_tools() {
    for t in [
        "qemu-system-x86_64",
        "busybox",
        "candump",
        "cansend",
        "cangen",
        "canplayer",
        "xz",
        "apt-get",
    ] {
        let ok = Command::new("sh")
            .args(["-c", &format!("command -v {t}")])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false);
        assert!(
            ok,
            "{t} is missing: `apt-get update && apt-get install -y qemu-system-x86 busybox-static can-utils xz-utils`"
        );
    }
    let ok = Command::new("python3")
        .args(["-c", "import cantools, rosbags, mcap_ros2"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    assert!(
        ok,
        "python3 cantools / rosbags / mcap-ros2-support is missing: `pip install cantools rosbags mcap mcap-ros2-support`"
    );
}

fn hex(d: &[u8]) -> String {
    d.iter().map(|b| format!("{b:02X}")).collect()
}

fn vib(f: f64, c: u8) -> String {
    let d = VibrationCommand {
        frequency_hz: f,
        counter: c,
    }
    .encode()
    .unwrap();
    format!("{:08X}#{}", can::VIBRATION_COMMAND.id, hex(&d))
}

fn spd(v: f64, c: u8) -> String {
    let d = SpeedCommand {
        speed_kmh: v,
        counter: c,
    }
    .encode()
    .unwrap();
    format!("{:08X}#{}", can::SPEED_COMMAND.id, hex(&d))
}

/// What the scenario injects, so the test knows the exact counts to expect.
struct Plan {
    script: String,
    flood_log: String,
    expect_valid: u64,
    flood_bad_checksum: u64,
    flood_unknown: u64,
    cangen_frames: u64,
}

fn plan(flood_rounds: u64, cangen_frames: u64) -> Plan {
    // Flood file: each round one valid vibration command among 100 bad frames (bad checksum on
    // the command id, unknown ids), sent back to back by canplayer.
    let mut flood = String::new();
    let (mut bad_ck, mut unknown) = (0, 0);
    for k in 0..flood_rounds {
        // After counters 0 (first command) and 2 (the 1 Hz frame): 3, 4, ...
        let counter = ((k + 3) % 16) as u8;
        let f = 5.0 + (k % 10) as f64;
        for j in 0..100u32 {
            if j % 2 == 0 {
                let mut d = VibrationCommand {
                    frequency_hz: 7.0,
                    counter: 0,
                }
                .encode()
                .unwrap();
                d[7] ^= 0x5A;
                writeln!(
                    flood,
                    "(1700000000.000000) vcan0 {:08X}#{}",
                    can::VIBRATION_COMMAND.id,
                    hex(&d)
                )
                .unwrap();
                bad_ck += 1;
            } else {
                writeln!(
                    flood,
                    "(1700000000.000000) vcan0 {:08X}#00112233",
                    0x18FF_4000 + j
                )
                .unwrap();
                unknown += 1;
            }
        }
        writeln!(flood, "(1700000000.000000) vcan0 {}", vib(f, counter)).unwrap();
    }
    let id = can::VIBRATION_COMMAND.id;
    let good = vib(12.5, 0);
    let mut short = good.clone();
    short.truncate(short.len() - 2);
    let mut bad = vib(11.0, 1).into_bytes();
    let n = bad.len();
    bad[n - 3] = if bad[n - 3] == b'0' { b'1' } else { b'0' };
    let bad = String::from_utf8(bad).unwrap();
    let na = format!(
        "{:08X}#{}",
        id,
        hex(&can::VIBRATION_COMMAND.pack(&[0xFFFF, 2, 0]))
    );
    let script = format!(
        r#"set -u
log() {{ echo "VMTEST $*"; }}
wait_for() {{ # pattern file seconds
  i=0; while ! grep -q "$1" "$2" 2>/dev/null; do i=$((i+1)); [ $i -gt $(($3*10)) ] && {{ log "timeout waiting for '$1'"; return 1; }}; sleep 0.1; done; }}
up() {{ cut -d' ' -f1 /proc/uptime; }}
# The twin starts before its interface exists: a clear error, then it connects.
TWIN_LOG=info twin run --no-ros --can vcan0 --time-scale max --duration 1.6 --quiet --record bag > twin.out 2> twin.err &
TWIN=$!
wait_for "does not exist" twin.err 60 && log "missing interface reported"
ip link add dev vcan0 type vcan && ip link set up vcan0
candump -L vcan0 > dump.log &
DUMP=$!
wait_for "connected" twin.err 60 && log "connected at $(up)"
wait_for "vcan0 0CFE45F0" dump.log 120 && log "first status frame at $(up)"
cansend vcan0 {good}
cansend vcan0 {spd}
sleep 0.3
# Address claim: a Request for Address Claimed (global, from the null address) is answered;
# a lower NAME takes 0x80, the twin moves to 0x82 (0x81 was heard: the PLC's); a higher NAME
# for 0x82 loses; a Request to 0x82 is answered.
cansend vcan0 18EAFFFE#00EE00
cansend vcan0 18EEFF80#0100000000000000
wait_for "vcan0 18FF1082" dump.log 120 && log "status from 0x82"
cansend vcan0 18EEFF82#FFFFFFFFFFFFFFFF
cansend vcan0 18EA82FE#00EE00
sleep 0.3
# Bad traffic: short frame, bad checksum, repeated counter, stale counter, unknown ids,
# 11-bit frame, remote frame, error frame, n/a value, a valid frame with an invalid value.
cansend vcan0 {short}
cansend vcan0 {bad}
cansend vcan0 {good}
cansend vcan0 {stale}
cansend vcan0 18FF3081#0011223344556677
cansend vcan0 123#1122
cansend vcan0 {id:08X}#R
cansend vcan0 20000004#0000000000000000
cansend vcan0 {na}
cansend vcan0 {toohigh}
sleep 0.3
# Floods: canplayer (valid commands among bad frames) and cangen (unknown ids) at once.
T0=$(up)
cangen vcan0 -e -I 1ABCDE00 -L 8 -D i -g 0 -n {cangen} &
GEN=$!
canplayer -I /flood.log; echo "VMTEST canplayer exit $?"
wait $GEN
T1=$(up)
log "flood sent in $T0 .. $T1 s"
# The bus goes down and comes back.
ip link set down vcan0
wait_for "CAN bus vcan0 lost" twin.err 30 && log "bus loss reported"
ip link set up vcan0
# candump ends when its interface goes down: a new one appends.
candump -L vcan0 >> dump.log &
DUMP=$!
i=0; while [ $(grep -c "connected" twin.err) -lt 2 ] && [ $i -lt 300 ]; do sleep 0.1; i=$((i+1)); done
log "reconnected: $(grep -c connected twin.err) connections"
# Silence -> stale fallback of both streams; then the PLC logic for 4 cycles (any counter
# starts a stream after a fallback), then silence again -> the vibration stream falls back.
# Both streams must have fallen back (speed first: its last frame is older) before the PLC
# starts, or its first command meets the flood's counter and is refused as stale.
i=0; while [ $(grep -c "CAN command stale" twin.err) -lt 2 ] && [ $i -lt 3000 ]; do sleep 0.1; i=$((i+1)); done
[ $(grep -c "CAN command stale" twin.err) -ge 2 ] && log "stale fallback reported"
plc_controller --can vcan0 --limit 9000 --frames 4 --idle 120 > plc.out 2>&1
log "plc_controller exit $?"
i=0; while [ $(grep -c "CAN command stale" twin.err) -lt 3 ] && [ $i -lt 3000 ]; do sleep 0.1; i=$((i+1)); done
log "stale fallbacks: $(grep -c 'CAN command stale' twin.err)"
wait $TWIN; log "twin exit $?"
sleep 0.2; kill $DUMP
echo "=== twin.out"; cat twin.out
echo "=== twin.err"; grep -E "CAN|can|stale|ERROR|WARN|panic" twin.err | head -40
echo "=== plc.out"; cat plc.out
echo "=== candump"; cat dump.log | grep -v -E "1ABCDE00|18FF40|18FF3081|18FF2081|18FF2181"
echo "=== bag"; tar -cf - bag | gzip -1 | base64
echo "=== end"
"#,
        spd = spd(2.5, 0),
        stale = vib(11.0, 9),
        na = na,
        toohigh = vib(1.0, 2),
        cangen = cangen_frames,
    );
    Plan {
        script,
        flood_log: flood,
        // first vibration + speed + first good-again? (no: the repeat is refused) + flood +
        // the out-of-range-but-valid-frame (1 Hz, accepted by the bridge, refused by the runtime).
        expect_valid: 2 + flood_rounds + 1,
        flood_bad_checksum: bad_ck,
        flood_unknown: unknown,
        cangen_frames,
    }
}

fn section<'a>(console: &'a str, name: &str) -> &'a str {
    let start = console
        .find(&format!("=== {name}\n"))
        .map(|i| i + name.len() + 5)
        .unwrap_or(console.len());
    let end = console[start..]
        .find("\n=== ")
        .map(|i| start + i)
        .unwrap_or(console.len());
    &console[start..end]
}

fn run_vm(p: &Plan, timeout_s: u64) -> String {
    require_tools();
    let twin = binary("TWIN_BIN", "twin");
    let plc = binary("PLC_CONTROLLER_BIN", "plc_controller");
    let cache = target_dir().join("can-vm");
    std::fs::create_dir_all(&cache).unwrap();
    let scen = cache.join("scenario.sh");
    std::fs::write(&scen, &p.script).unwrap();
    let flood = cache.join("flood.log");
    std::fs::write(&flood, &p.flood_log).unwrap();
    // The flood file goes into the initramfs as an extra "binary"-less file: append it.
    let vm = root().join("tests/vm");
    let st = Command::new("bash")
        .arg(vm.join("build-initramfs.sh"))
        .arg(&cache)
        .arg(&scen)
        .arg(&twin)
        .arg(&plc)
        .env("EXTRA_FILES", &flood)
        .status()
        .unwrap();
    assert!(st.success(), "building the VM failed");
    let out = Command::new("bash")
        .arg(vm.join("run-vm.sh"))
        .arg(&cache)
        .arg(timeout_s.to_string())
        .output()
        .unwrap();
    let console = String::from_utf8_lossy(&out.stdout).replace('\r', "");
    std::fs::write(cache.join("console.log"), &console).unwrap();
    assert!(
        console.contains("VMTEST summary done"),
        "the VM did not finish (timeout or crash); console in {}:\n{}",
        cache.join("console.log").display(),
        &console[console.len().saturating_sub(4000)..]
    );
    console
}

fn decode_dump(console: &str, name: u64) -> Value {
    let dir = target_dir().join("can-vm");
    let path = dir.join("candump.log");
    std::fs::write(&path, section(console, "candump")).unwrap();
    let out = Command::new("python3")
        .arg(root().join("tests/vm/decode_candump.py"))
        .arg(root().join("msgs/dbc/harvester.dbc"))
        .arg(&path)
        .arg(format!("{name:016X}"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The bag recorded in the VM (printed as a base64 tar.gz), unpacked under the cache.
fn unpack_bag(console: &str) -> std::path::PathBuf {
    let cache = target_dir().join("can-vm");
    let b64 = cache.join("bag.tar.gz.b64");
    std::fs::write(&b64, section(console, "bag")).unwrap();
    let out = cache.join("bag-out");
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    let st = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "base64 -d '{}' | tar -xzf - -C '{}'",
            b64.display(),
            out.display()
        ))
        .status()
        .unwrap();
    assert!(
        st.success(),
        "unpacking the VM's bag {} failed",
        b64.display()
    );
    out.join("bag")
}

/// The frames topic of the VM's bag: every frame the bridge read and wrote, with the
/// commands cansend injected, the bad traffic, the address-claim traffic and the status.
fn check_bag(bag_dir: &std::path::Path, b: &Value, name: u64) {
    let bag = bags::Bag::open(bag_dir).unwrap_or_else(|e| panic!("{}: {e}", bag_dir.display()));
    let frames: Vec<Frame> = bag
        .read_topic::<Frame>("/harvester/can/frames")
        .unwrap()
        .into_iter()
        .map(|(t, f)| {
            assert_eq!(f.header.stamp.as_nanos() as u64, t, "stamp = log time");
            f
        })
        .collect();
    let rx: Vec<&Frame> = frames
        .iter()
        .filter(|f| f.header.frame_id == "rx")
        .collect();
    let tx: Vec<&Frame> = frames
        .iter()
        .filter(|f| f.header.frame_id == "tx")
        .collect();
    assert_eq!(rx.len() + tx.len(), frames.len(), "direction rx or tx");
    // Exactly what the bridge counted: nothing read or written is missing.
    assert_eq!(Some(rx.len() as u64), b["rx_frames"].as_u64(), "{b}");
    assert_eq!(Some(tx.len() as u64), b["tx_frames"].as_u64(), "{b}");
    let good = VibrationCommand {
        frequency_hz: 12.5,
        counter: 0,
    }
    .encode()
    .unwrap();
    let has = |v: &[&Frame], id: u32, data: &[u8]| {
        v.iter()
            .any(|f| f.id == id && f.is_extended && f.payload() == data)
    };
    assert!(
        has(&rx, can::VIBRATION_COMMAND.id, &good),
        "the first command"
    );
    assert!(
        has(&rx, 0x18EE_FF80, &1u64.to_le_bytes()),
        "the rival claim"
    );
    assert!(has(&rx, 0x18EA_FFFE, &[0x00, 0xEE, 0x00]), "the request");
    assert!(rx
        .iter()
        .any(|f| f.is_rtr && f.id == can::VIBRATION_COMMAND.id));
    assert!(rx.iter().any(|f| f.is_error));
    assert!(rx
        .iter()
        .any(|f| !f.is_extended && f.id == 0x123 && f.payload() == [0x11, 0x22]));
    for sa in [0x80, 0x82] {
        let (id, data) = j1939::address_claimed(name, sa);
        assert!(has(&tx, id, &data), "claim from 0x{sa:02X}");
    }
    let status: Vec<&&Frame> = tx
        .iter()
        .filter(|f| j1939::pgn(f.id) == can::HARVESTER_STATUS.pgn)
        .collect();
    for f in &status {
        assert!(can::decode(f.id, f.payload()).is_ok(), "{f:?}");
    }
    let from = |sa: u8| {
        status
            .iter()
            .filter(|f| j1939::source_address(f.id) == sa)
            .count()
    };
    assert!(
        from(0x80) >= 1 && from(0x82) >= 1,
        "status from 0x80 then 0x82"
    );
    assert_eq!(from(0x80) + from(0x82), status.len());
    let t: Vec<f64> = status
        .iter()
        .map(|f| f.header.stamp.as_secs_f64())
        .collect();
    assert!(
        t.windows(2).all(|w| w[1] > w[0]) && t[t.len() - 1] <= 1.65,
        "status frames at their PLC cycles: {t:?}"
    );
    // The Python readers decode every message, the frames with the bag's own schema.
    let topics: serde_json::Map<String, Value> = bag
        .info()
        .topics
        .iter()
        .map(|t| (t.name.clone(), json!(t.message_count)))
        .collect();
    let expect = json!({
        "topics": topics,
        "values": [{"topic": "/harvester/can/frames", "index": 0, "field": "is_extended", "value": true}],
    });
    let path = target_dir().join("can-vm").join("bag-expect.json");
    std::fs::write(&path, expect.to_string()).unwrap();
    let out = Command::new("python3")
        .arg(root().join("tests/python/bags/check_bag.py"))
        .arg(bag_dir)
        .arg("--msg-dir")
        .arg(root().join("msgs/msg"))
        .arg("--expect")
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "check_bag.py on the VM's bag:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!(
        "bag: {} frames ({} rx, {} tx), {} status frames; {}",
        frames.len(),
        rx.len(),
        tx.len(),
        status.len(),
        String::from_utf8_lossy(&out.stdout).trim()
    );
}

fn bridge_json(console: &str) -> Value {
    let line = console
        .lines()
        .find_map(|l| l.strip_prefix("can bridge: "))
        .unwrap_or_else(|| panic!("no bridge summary:\n{console}"));
    serde_json::from_str(line).unwrap()
}

#[test]
fn twin_on_vcan_in_a_vm() {
    let p = plan(20, 5000);
    let console = run_vm(&p, 900);
    println!("{}", section(&console, "twin.err"));
    for m in [
        "missing interface reported",
        "bus loss reported",
        "plc_controller exit 0",
        "stale fallback reported",
        "twin exit 0",
    ] {
        assert!(console.contains(&format!("VMTEST {m}")), "{m}:\n{console}");
    }
    let b = bridge_json(&console);
    println!("bridge: {b:#}");
    let n = |k: &str| b[k].as_u64().unwrap_or_else(|| panic!("{k} in {b}"));
    let plc_cycles = 4;
    // Valid frames: none lost to the bad traffic and the floods.
    assert_eq!(n("commands_accepted"), p.expect_valid + plc_cycles, "{b}");
    assert_eq!(
        n("setpoints_rejected"),
        1,
        "1 Hz is refused by the setpoint validation"
    );
    assert_eq!(n("bad_length"), 1);
    assert_eq!(n("bad_checksum"), 1 + p.flood_bad_checksum);
    assert_eq!(n("repeated_counter"), 1);
    assert_eq!(n("stale_counter"), 1);
    assert_eq!(n("not_available"), 1);
    assert_eq!(n("remote_frames"), 1);
    assert!(n("error_frames") >= 1, "{b}");
    // Unknown ids: 18FF3081, the 11-bit frame, the flood's and cangen's (the monitor socket
    // may drop some of these under the flood; commands have their own socket).
    let unknown = 2 + p.flood_unknown + p.cangen_frames;
    assert!(
        n("unknown_id") <= unknown && n("unknown_id") >= unknown * 9 / 10,
        "{b}"
    );
    assert_eq!(
        n("stale_fallbacks"),
        3,
        "vibration + speed, then vibration again"
    );
    assert!(n("connects") >= 2 && n("bus_lost") >= 1, "{b}");
    // Address claim: moved once, defended once, two requests answered, one claim per
    // connection; claimed at 0x82 in the end.
    assert_eq!(
        (
            n("address_changes"),
            n("address_contests"),
            n("claim_requests"),
            n("cannot_claim")
        ),
        (1, 2, 2, 0),
        "{b}"
    );
    assert_eq!(n("claims_sent"), n("connects") + 4, "{b}");
    assert_eq!(n("source_address"), 0x82);
    assert_eq!(b["address_state"], "claimed");
    assert_eq!(b["command_timeout_s"].as_f64(), Some(0.3));
    let name =
        u64::from_str_radix(b["name"].as_str().unwrap().trim_start_matches("0x"), 16).unwrap();
    // The twin's frames, decoded by cantools from candump's log.
    let d = decode_dump(&console, name);
    println!("candump decoded: {d:#}");
    let c = &d["counts"];
    let hs = c["HarvesterStatus"].as_u64().unwrap();
    assert!(hs >= 8, "{d}");
    for m in [
        "RearHitchStatus",
        "WheelBasedSpeedDist",
        "GroundBasedSpeedDist",
        "HarvesterSetpoints",
    ] {
        let k = c[m].as_u64().unwrap_or(0);
        assert!(
            k + 1 >= hs && k <= hs + 1,
            "{m}: {k} frames vs {hs} status frames"
        );
    }
    assert_eq!(d["undecodable"], 0);
    assert!(d["bad_crc"].as_object().unwrap().is_empty(), "{d}");
    // HarvesterStatus from 0x80, then only from 0x82; the twin's claims (and answers) on the
    // bus from both addresses, the rival's claims beside them.
    let runs: Vec<u64> = d["status_sources"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r[0].as_u64().unwrap())
        .collect();
    assert_eq!(runs, vec![0x80, 0x82], "{d}");
    let claims = d["claims"].as_array().unwrap();
    let ours = |sa: u64| {
        claims
            .iter()
            .filter(|c| c["sa"] == sa && c["name"].as_u64() == Some(name))
            .count()
    };
    assert!(ours(0x80) >= 1 && ours(0x82) >= 3, "{d}");
    // Nothing but claims within 250 ms (candump's wall clock) of claiming an address.
    let holdoff = d["claim_holdoff"].as_array().unwrap();
    assert!(holdoff.iter().any(|h| h["sa"] == 0x82), "{d}");
    for h in holdoff {
        let gap = h["gap_s"].as_f64().unwrap_or(f64::INFINITY);
        assert!(gap >= 0.25, "a frame {gap} s after claiming: {h}");
    }
    check_bag(&unpack_bag(&console), &b, name);
    let f: Vec<f64> = d["frequency_setpoints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        f.contains(&12.5) || f.iter().any(|x| (5.0..=14.0).contains(x)),
        "commands applied: {f:?}"
    );
    assert!(
        d["speed_setpoints"]
            .as_array()
            .unwrap()
            .iter()
            .any(|v| v.as_f64() == Some(2.5)),
        "{d}"
    );
    assert!(
        d["sources"].as_array().unwrap().iter().any(|v| v == 2),
        "source CAN seen: {d}"
    );
    assert_eq!(d["fallback_seen"], true, "{d}");
    let last = &d["last_setpoints"];
    assert_eq!(
        last["FrequencySetpoint"].as_f64(),
        Some(0.0),
        "fallback: vibration off"
    );
    assert_eq!(
        last["SpeedSetpoint"].as_f64(),
        Some(0.0),
        "fallback: speed 0"
    );
    // The closed loop ran over the bus.
    let plc = section(&console, "plc.out");
    assert!(plc.contains("4 status frames, 0 refused"), "{plc}");
    // Figures for the note.
    println!(
        "BENCH in the TCG VM: peak {} frames/s read by the bridge; command-to-setpoint latency mean {:.0} µs, max {} µs over {} commands; flood: {}",
        n("peak_rx_per_s"),
        n("latency_sum_us") as f64 / n("latency_count").max(1) as f64,
        n("latency_max_us"),
        n("latency_count"),
        console.lines().find(|l| l.contains("flood sent")).unwrap_or("")
    );
}

/// Larger floods only (figures, not assertions beyond sanity): `cargo test -p
/// integration_tests --test can_vm -- --ignored --nocapture`.
#[test]
#[ignore]
fn can_bridge_throughput_bench() {
    let p = plan(200, 50000);
    let console = run_vm(&p, 1200);
    let b = bridge_json(&console);
    let n = |k: &str| b[k].as_u64().unwrap_or(0);
    println!(
        "BENCH: {} frames read, peak {} frames/s; {} of {} valid commands accepted; latency mean {:.0} µs max {} µs; {}",
        n("rx_frames"),
        n("peak_rx_per_s"),
        n("commands_accepted"),
        p.expect_valid + 4,
        n("latency_sum_us") as f64 / n("latency_count").max(1) as f64,
        n("latency_max_us"),
        console.lines().find(|l| l.contains("flood sent")).unwrap_or("")
    );
}
