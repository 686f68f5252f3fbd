//! CDR as ROS 2 encodes it: hand-computed golden byte sequences, round trips of every type,
//! and errors (never panics) for truncated or garbage input.

mod common;

use msgs::builtin_interfaces::Time;
use msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use msgs::geometry_msgs::{Vector3, Wrench, WrenchStamped};
use msgs::harvester_msgs::{FieldObservation, PlcStatus};
use msgs::rosgraph_msgs::Clock;
use msgs::std_msgs::Header;
use msgs::{from_cdr, to_cdr, MsgError, RosMessage};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

const HDR: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

fn payload(body: &[u8]) -> Vec<u8> {
    let mut v = HDR.to_vec();
    v.extend_from_slice(body);
    v
}

#[test]
fn golden_clock() {
    let msg = Clock {
        clock: Time { sec: 1, nanosec: 2 },
    };
    let expect = payload(&[1, 0, 0, 0, 2, 0, 0, 0]);
    assert_eq!(to_cdr(&msg).unwrap(), expect);
    assert_eq!(from_cdr::<Clock>(&expect).unwrap(), msg);
    // Clock and Time share their bytes; only the DDS type name tells them apart.
    assert_eq!(to_cdr(&msg.clock).unwrap(), expect);
}

#[test]
fn golden_header() {
    let msg = Header::new(Time { sec: 1, nanosec: 2 }, "a");
    let expect = payload(&[
        1, 0, 0, 0, // stamp.sec
        2, 0, 0, 0, // stamp.nanosec
        2, 0, 0, 0, // frame_id length, NUL included
        b'a', 0, // bytes, NUL
    ]);
    assert_eq!(to_cdr(&msg).unwrap(), expect);
    assert_eq!(from_cdr::<Header>(&expect).unwrap(), msg);
}

#[test]
fn golden_empty_header() {
    // An empty string is not empty on the wire: length 1 and the NUL.
    let expect = payload(&[0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0]);
    assert_eq!(to_cdr(&Header::default()).unwrap(), expect);
}

#[test]
fn golden_can_frame() {
    // Bytes of rosbags' serialize_cdr for the same message (an independent encoder): the
    // uint8[8] array has no length prefix, `id` is aligned to 4 after the frame_id string.
    let msg = msgs::can_msgs::Frame {
        header: Header::new(
            Time {
                sec: 12,
                nanosec: 500_000_000,
            },
            "rx",
        ),
        ..common::can_frame()
    };
    let expect = payload(&[
        12, 0, 0, 0, 0x00, 0x65, 0xCD, 0x1D, // stamp
        3, 0, 0, 0, b'r', b'x', 0, 0, // frame_id "rx", NUL, 1 byte of padding
        0x81, 0x20, 0xFF, 0x18, // id
        0, 1, 0, 8, // is_rtr, is_extended, is_error, dlc
        1, 2, 3, 4, 5, 6, 7, 0xAB, // data
    ]);
    assert_eq!(to_cdr(&msg).unwrap(), expect);
    assert_eq!(from_cdr::<msgs::can_msgs::Frame>(&expect).unwrap(), msg);
    assert_eq!(msg.payload(), &[1, 2, 3, 4, 5, 6, 7, 0xAB]);
}

#[test]
fn golden_plc_status() {
    let msg = PlcStatus {
        header: Header::new(
            Time {
                sec: 10,
                nanosec: 500_000_000,
            },
            "ab",
        ),
        sequence_number: 7,
        draught_force_n: 12_000.0,
        vibration_frequency_hz: 10.0,
        vibration_amplitude_m: 0.25,
        forward_speed_kmh: 7.5,
        working_depth_m: 0.125,
        vibration_frequency_setpoint_hz: 10.0,
        forward_speed_setpoint_kmh: 8.0,
        vibration_state: PlcStatus::VIBRATION_ON,
    };
    #[rustfmt::skip]
    let expect = payload(&[
        // offsets are relative to the end of the encapsulation header
        0x0a, 0, 0, 0,                              //  0 header.stamp.sec = 10
        0x00, 0x65, 0xcd, 0x1d,                     //  4 header.stamp.nanosec = 500_000_000
        3, 0, 0, 0,                                 //  8 frame_id length 3
        b'a', b'b', 0,                              // 12 "ab" NUL
        0,                                          // 15 pad to 4
        7, 0, 0, 0,                                 // 16 sequence_number
        0, 0, 0, 0,                                 // 20 pad to 8
        0, 0, 0, 0, 0, 0x70, 0xc7, 0x40,            // 24 draught_force_n = 12000
        0, 0, 0, 0, 0, 0, 0x24, 0x40,               // 32 vibration_frequency_hz = 10
        0, 0, 0, 0, 0, 0, 0xd0, 0x3f,               // 40 vibration_amplitude_m = 0.25
        0, 0, 0, 0, 0, 0, 0x1e, 0x40,               // 48 forward_speed_kmh = 7.5
        0, 0, 0, 0, 0, 0, 0xc0, 0x3f,               // 56 working_depth_m = 0.125
        0, 0, 0, 0, 0, 0, 0x24, 0x40,               // 64 vibration_frequency_setpoint_hz = 10
        0, 0, 0, 0, 0, 0, 0x20, 0x40,               // 72 forward_speed_setpoint_kmh = 8
        2,                                          // 80 vibration_state = ON
    ]);
    assert_eq!(to_cdr(&msg).unwrap(), expect);
    assert_eq!(expect.len(), 85);
    assert_eq!(from_cdr::<PlcStatus>(&expect).unwrap(), msg);
}

#[test]
fn golden_wrench_stamped() {
    let msg = WrenchStamped {
        header: Header::default(),
        wrench: Wrench {
            force: Vector3::new(1.0, 2.0, 3.0),
            torque: Vector3::new(0.0, 0.0, -1.0),
        },
    };
    #[rustfmt::skip]
    let expect = payload(&[
        0, 0, 0, 0, 0, 0, 0, 0,                     //  0 stamp
        1, 0, 0, 0, 0,                              //  8 frame_id "" = length 1, NUL
        0, 0, 0,                                    // 13 pad to 8 (the next field is a float64)
        0, 0, 0, 0, 0, 0, 0xf0, 0x3f,               // 16 force.x = 1
        0, 0, 0, 0, 0, 0, 0x00, 0x40,               // 24 force.y = 2
        0, 0, 0, 0, 0, 0, 0x08, 0x40,               // 32 force.z = 3
        0, 0, 0, 0, 0, 0, 0, 0,                     // 40 torque.x
        0, 0, 0, 0, 0, 0, 0, 0,                     // 48 torque.y
        0, 0, 0, 0, 0, 0, 0xf0, 0xbf,               // 56 torque.z = -1
    ]);
    assert_eq!(to_cdr(&msg).unwrap(), expect);
    assert_eq!(from_cdr::<WrenchStamped>(&expect).unwrap(), msg);
}

#[test]
fn golden_diagnostic_array() {
    let msg = DiagnosticArray {
        header: Header::default(),
        status: vec![DiagnosticStatus {
            level: DiagnosticStatus::WARN,
            name: "a".into(),
            message: String::new(),
            hardware_id: String::new(),
            values: vec![KeyValue::new("k", "v")],
        }],
    };
    #[rustfmt::skip]
    let expect = payload(&[
        0, 0, 0, 0, 0, 0, 0, 0,                     //  0 stamp
        1, 0, 0, 0, 0,                              //  8 frame_id ""
        0, 0, 0,                                    // 13 pad to 4
        1, 0, 0, 0,                                 // 16 status count
        1,                                          // 20 level = WARN (one octet)
        0, 0, 0,                                    // 21 pad to 4
        2, 0, 0, 0, b'a', 0,                        // 24 name "a"
        0, 0,                                       // 30 pad
        1, 0, 0, 0, 0,                              // 32 message ""
        0, 0, 0,                                    // 37 pad
        1, 0, 0, 0, 0,                              // 40 hardware_id ""
        0, 0, 0,                                    // 45 pad
        1, 0, 0, 0,                                 // 48 values count
        2, 0, 0, 0, b'k', 0,                        // 52 key "k"
        0, 0,                                       // 58 pad
        2, 0, 0, 0, b'v', 0,                        // 60 value "v"
    ]);
    assert_eq!(to_cdr(&msg).unwrap(), expect);
    assert_eq!(from_cdr::<DiagnosticArray>(&expect).unwrap(), msg);
}

#[test]
fn big_endian_payloads_decode() {
    let be = [0x00, 0x00, 0x00, 0x00, 0, 0, 0, 1, 0, 0, 0, 2];
    assert_eq!(
        from_cdr::<Clock>(&be).unwrap(),
        Clock {
            clock: Time { sec: 1, nanosec: 2 }
        }
    );
}

#[test]
fn dds_padding_is_accepted_but_not_more() {
    // Header "a" has a 14-byte body; DDS writers pad the payload to 16 bytes and put the
    // padding length into the options (00 02).
    let mut padded = to_cdr(&Header::new(Time::ZERO, "a")).unwrap();
    padded[3] = 0x02;
    padded.extend_from_slice(&[0, 0]);
    assert_eq!(from_cdr::<Header>(&padded).unwrap().frame_id, "a");
    padded.extend_from_slice(&[0, 0]);
    assert!(matches!(
        from_cdr::<Header>(&padded),
        Err(MsgError::TrailingBytes { count: 4, .. })
    ));
}

fn round_trip<T: RosMessage + PartialEq + std::fmt::Debug>(sample: &T) {
    let bytes = to_cdr(sample).unwrap();
    assert_eq!(bytes[..4], HDR, "{}", T::TYPE_NAME);
    let back: T = from_cdr(&bytes).unwrap();
    assert_eq!(&back, sample, "{}", T::TYPE_NAME);
    assert_eq!(to_cdr(&back).unwrap(), bytes, "{}", T::TYPE_NAME);
}

#[test]
fn round_trips() {
    round_trip(&common::time());
    round_trip(&common::header());
    round_trip(&common::vector3());
    round_trip(&common::wrench());
    round_trip(&common::wrench_stamped());
    round_trip(&common::clock());
    round_trip(&common::key_value());
    round_trip(&common::diagnostic_status());
    round_trip(&common::diagnostic_array());
    round_trip(&DiagnosticArray::default());
    round_trip(&common::plc_status());
    round_trip(&common::vibration_command());
    round_trip(&common::speed_command());
    round_trip(&common::field_observation());
    round_trip(&common::can_frame());
    round_trip(&FieldObservation::default());
}

#[test]
fn nan_survives_bit_for_bit() {
    // "Not measured" is NaN; it must come back as NaN (PartialEq cannot show that).
    let obs = FieldObservation {
        drawbar_power_kw: f64::NAN,
        ..common::field_observation()
    };
    let back: FieldObservation = from_cdr(&to_cdr(&obs).unwrap()).unwrap();
    assert!(back.drawbar_power_kw.is_nan());
    assert_eq!(back.draught_n, obs.draught_n);
}

/// Every strict prefix of a valid payload is an error, and the right one.
fn truncations_fail<T: RosMessage + std::fmt::Debug>(sample: &T) {
    let bytes = to_cdr(sample).unwrap();
    for len in 0..bytes.len() {
        match from_cdr::<T>(&bytes[..len]) {
            Err(MsgError::MissingEncapsulation { .. }) if len < 4 => {}
            Err(MsgError::Truncated { .. }) if len >= 4 => {}
            other => panic!(
                "{} cut to {len} of {} bytes: {other:?}",
                T::TYPE_NAME,
                bytes.len()
            ),
        }
    }
}

#[test]
fn truncated_payloads_are_errors() {
    truncations_fail(&common::time());
    truncations_fail(&common::header());
    truncations_fail(&common::wrench_stamped());
    truncations_fail(&common::clock());
    truncations_fail(&common::diagnostic_array());
    truncations_fail(&common::plc_status());
    truncations_fail(&common::vibration_command());
    truncations_fail(&common::speed_command());
    truncations_fail(&common::field_observation());
    truncations_fail(&common::can_frame());
}

#[test]
fn wrong_representation_is_an_error() {
    let mut bytes = to_cdr(&common::clock()).unwrap();
    for id in [[0x00, 0x03], [0x00, 0x11], [0x01, 0x00], [0xff, 0xff]] {
        bytes[..2].copy_from_slice(&id);
        let err = from_cdr::<Clock>(&bytes).unwrap_err();
        assert_eq!(err, MsgError::UnsupportedRepresentation { id });
        assert!(
            err.to_string().contains("unsupported CDR representation"),
            "{err}"
        );
    }
    assert_eq!(
        from_cdr::<Clock>(&[]),
        Err(MsgError::MissingEncapsulation { len: 0 })
    );
}

#[test]
fn invalid_values_are_errors() {
    // frame_id that is not UTF-8.
    let bad_utf8 = payload(&[0, 0, 0, 0, 0, 0, 0, 0, 3, 0, 0, 0, 0xff, 0xfe, 0]);
    let err = from_cdr::<Header>(&bad_utf8).unwrap_err();
    assert!(matches!(err, MsgError::Invalid { .. }), "{err:?}");
    assert!(err.to_string().contains("UTF-8"), "{err}");

    // A bool other than 0/1 (none of our messages has one yet; the codec must still refuse).
    #[derive(Debug, Serialize, Deserialize)]
    struct Flag {
        on: bool,
    }
    assert!(from_cdr::<Flag>(&payload(&[1])).unwrap().on);
    assert!(matches!(
        from_cdr::<Flag>(&payload(&[2])),
        Err(MsgError::Invalid { .. })
    ));

    // A string or sequence length far beyond the payload is a clean truncation, without
    // trying to allocate for it.
    let huge_string = payload(&[0, 0, 0, 0, 0, 0, 0, 0, 0xff, 0xff, 0xff, 0xff, 0]);
    assert!(matches!(
        from_cdr::<Header>(&huge_string),
        Err(MsgError::Truncated { .. })
    ));
    let huge_seq = payload(&[
        0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0xff, 0xff, 0xff, 0xff,
    ]);
    assert!(matches!(
        from_cdr::<DiagnosticArray>(&huge_seq),
        Err(MsgError::Truncated { .. })
    ));

    // Garbage after a valid message.
    let mut long = to_cdr(&common::clock()).unwrap();
    long.extend_from_slice(b"garbage");
    assert!(matches!(
        from_cdr::<Clock>(&long),
        Err(MsgError::TrailingBytes { count: 7, .. })
    ));
}

/// A small deterministic generator (SplitMix64), so that the garbage is the same every run.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// Random payloads and single-byte mutations of a valid one: `from_cdr` may accept or reject
/// them, but must return (a panic fails the test).
fn garbage_never_panics<T: RosMessage>(sample: &T, rng: &mut Rng) {
    for _ in 0..2000 {
        let len = (rng.next() % 160) as usize;
        let mut bytes: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
        if len >= 4 && rng.next() & 3 != 0 {
            bytes[..4].copy_from_slice(&HDR);
        }
        let _ = from_cdr::<T>(&bytes);
    }
    let valid = to_cdr(sample).unwrap();
    for i in 0..valid.len() {
        for value in [0x00, 0x01, 0x7f, 0x80, 0xff, rng.next() as u8] {
            let mut bytes = valid.clone();
            bytes[i] = value;
            let _ = from_cdr::<T>(&bytes);
        }
    }
}

fn check_garbage<T: RosMessage + DeserializeOwned>(sample: &T) {
    garbage_never_panics(sample, &mut Rng(0x5eed_0000 + T::TYPE_NAME.len() as u64));
}

#[test]
fn garbage_is_rejected_or_decoded_never_a_panic() {
    check_garbage(&common::time());
    check_garbage(&common::header());
    check_garbage(&common::wrench_stamped());
    check_garbage(&common::clock());
    check_garbage(&common::diagnostic_array());
    check_garbage(&common::plc_status());
    check_garbage(&common::vibration_command());
    check_garbage(&common::speed_command());
    check_garbage(&common::field_observation());
    check_garbage(&common::can_frame());
}

#[test]
fn time_conversions() {
    assert_eq!(
        Time::from_nanos(-1_700_000_000),
        Time {
            sec: -2,
            nanosec: 300_000_000
        }
    );
    assert_eq!(
        Time::from_secs_f64(1.7),
        Time {
            sec: 1,
            nanosec: 700_000_000
        }
    );
    assert_eq!(
        Time {
            sec: -2,
            nanosec: 300_000_000
        }
        .as_nanos(),
        -1_700_000_000
    );
    assert_eq!(Time::from_nanos(i64::MAX).sec, i32::MAX);
    assert_eq!(Time::from_secs_f64(f64::NAN), Time::ZERO);
    assert!(
        (Time {
            sec: 3,
            nanosec: 250_000_000
        }
        .as_secs_f64()
            - 3.25)
            .abs()
            < 1e-12
    );
}
