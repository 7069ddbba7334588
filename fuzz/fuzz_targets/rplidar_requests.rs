//! RPLIDAR requests and responses: the emulator's request parser and the
//! host's response parsers must take any bytes without panicking, and a
//! request that parses encodes back to bytes that parse to it again.

#![no_main]

use libfuzzer_sys::fuzz_target;
use lidar_drivers::rplidar::{
    CONF_SCAN_MODE_NAME, DESCRIPTOR_LEN, Descriptor, DeviceInfo, Health, MAX_REQUEST_LEN,
    ModeName, RequestParser, SampleRate, conf_payload, conf_u16, conf_u32,
};

fuzz_target!(|data: &[u8]| {
    let mut parser = RequestParser::new();
    for &byte in data {
        if let Some(command) = parser.push(byte) {
            let mut out = [0u8; MAX_REQUEST_LEN];
            let mut again = RequestParser::new();
            let parsed: Vec<_> = command
                .encode(&mut out)
                .iter()
                .filter_map(|&b| again.push(b))
                .collect();
            assert_eq!(parsed, [command]);
        }
    }
    if let Some(bytes) = data.get(..DESCRIPTOR_LEN) {
        let bytes: [u8; DESCRIPTOR_LEN] = bytes.try_into().expect("seven bytes");
        if let Ok(descriptor) = Descriptor::parse(&bytes) {
            assert_eq!(Descriptor::parse(&descriptor.encode()), Ok(descriptor));
        }
    }
    let _ = DeviceInfo::parse(data).map(|info| info.family().to_string());
    let _ = Health::parse(data).map(|health| health.to_string());
    let _ = SampleRate::parse(data);
    if let Ok(value) = conf_payload(data, CONF_SCAN_MODE_NAME) {
        let _ = ModeName::from_conf(value).to_string();
        let _ = (conf_u16(value), conf_u32(value));
    }
});
