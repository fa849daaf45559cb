//! The RTDE protocol layer on arbitrary bytes: a stream cut into packages, each decoded as a
//! request and as a reply in both protocol versions, and against a recipe of every field type.
//! Whatever the bytes, the answer is a value or an error, never a panic.
#![no_main]

use aurl_real::rtde::{FieldType, Framer, Recipe, Reply, Request, Version};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let names: Vec<String> = (0..FieldType::ALL.len()).map(|k| format!("f{k}")).collect();
    let types: Vec<String> = FieldType::ALL.iter().map(|t| t.name().to_string()).collect();
    let recipe = Recipe::from_reply(Some(1), &names, &types).expect("every type is granted");
    let mut framer = Framer::new();
    // Fed in two pieces, as a socket might deliver them.
    let half = data.len() / 2;
    framer.push(&data[..half]);
    framer.push(&data[half..]);
    while let Some(package) = framer.next_package() {
        let Ok((kind, payload)) = package else { break };
        for version in [Version::V1, Version::V2] {
            let _ = Request::decode(kind, &payload, version);
            if let Ok(Reply::Data { payload, .. }) = Reply::decode(kind, &payload, version) {
                let _ = recipe.decode(&payload);
            }
        }
    }
});
