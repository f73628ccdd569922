# What `python -m dapcf.vehicle check` requires of the flight controller's parameters: ArduPilot
# Copter with firmware/ardupilot/dapcf_rotor.lua on the paper's 250-class quad-X (the set-up of
# docs/vehicle-setup.md, whose section "What `check` checks" is generated from this file:
# `python -m dapcf.vehicle_setup docs --out docs/vehicle-setup.md`).
#
# Each requirement: name (RC{n}_OPTION with n: [first, last] = any one of those parameters),
# exactly one of
#   equals: V        the value (within float32 rounding)
#   one_of: [V, ...] any of these
#   range: [lo, hi]  lo <= value <= hi (null: no bound on that side)
# optionally above: [OTHER, margin] (value >= OTHER + margin, OTHER read from the vehicle too),
# section (the set-up step of the guide), why, and fix (default: "set NAME to V").
# not_checked: parameters the guide names that no fixed value can check, and why.

requirements:
  - {name: FRAME_CLASS, equals: 1, section: 1, why: "Quad: four motors",
     fix: "set FRAME_CLASS to 1 (Quad) and reboot"}
  - {name: FRAME_TYPE, equals: 1, section: 1,
     why: "X: ArduPilot's motors 1..4 are DAPCF's rotors 0..3 (DESIGN §2)",
     fix: "set FRAME_TYPE to 1 (X) and reboot"}

  - {name: SERVO1_FUNCTION, equals: 33, section: 2, why: "Motor1 = rotor 0 (front-right); the script finds its outputs by function"}
  - {name: SERVO2_FUNCTION, equals: 34, section: 2, why: "Motor2 = rotor 1 (rear-left)"}
  - {name: SERVO3_FUNCTION, equals: 35, section: 2, why: "Motor3 = rotor 2 (front-left)"}
  - {name: SERVO4_FUNCTION, equals: 36, section: 2, why: "Motor4 = rotor 3 (rear-right)"}
  - {name: MOT_PWM_TYPE, one_of: [0, 6], section: 2, why: "PWM or DShot600: the script writes PWM in MOT_PWM_MIN..MAX",
     fix: "set MOT_PWM_TYPE to 0 (PWM) or 6 (DShot600) for your ESCs"}
  - {name: MOT_PWM_MIN, equals: 1000, section: 2, why: "the thrust mapping's PWM range; 0 would fall back to the RC calibration"}
  - {name: MOT_PWM_MAX, equals: 2000, section: 2, why: "the thrust mapping's PWM range; 0 would fall back to the RC calibration"}
  - {name: MOT_SAFE_DISARM, equals: 0, section: 2, why: "disarmed motors get MOT_PWM_MIN"}

  - {name: MOT_SPIN_ARM, range: [0.03, 0.2], section: 3, why: "the ESCs' dead zone + 0.02, measured with the motor test",
     fix: "measure the dead zone with the motor test (props off) and set MOT_SPIN_ARM to it + 0.02"}
  - {name: MOT_SPIN_MIN, range: [0.05, 0.3], above: [MOT_SPIN_ARM, 0.03], section: 3,
     why: "where thrust starts: a commanded thrust of 0 idles here",
     fix: "set MOT_SPIN_MIN to at least MOT_SPIN_ARM + 0.03 (about 0.15)"}
  - {name: MOT_SPIN_MAX, equals: 0.95, section: 3, why: "where thrust saturates (default)"}
  - {name: MOT_THST_EXPO, range: [-1, 1], section: 3,
     why: "the thrust curve the script inverts; ArduPilot's range (the check cannot tell a fitted value from the default)",
     fix: "fit MOT_THST_EXPO from a thrust-stand run (ArduPilot's motor thrust scaling page)"}

  - {name: BATT_MONITOR, equals: 4, section: 4, why: "analog voltage and current: the voltage the compensation uses"}
  - {name: MOT_BAT_VOLT_MAX, equals: 16.8, section: 4, why: "4S at 4.2 V per cell: the full pack the thrust fractions refer to"}
  - {name: MOT_BAT_VOLT_MIN, equals: 13.2, section: 4, why: "4S at 3.3 V per cell"}
  - {name: MOT_BAT_IDX, equals: 0, section: 4, why: "the battery monitor used for compensation"}
  - {name: MOT_OPTIONS, equals: 0, section: 4, why: "compensation from the filtered, sag-corrected voltage"}

  - {name: SCR_ENABLE, equals: 1, section: 5, why: "Lua scripting on (reboot to see the other SCR_ parameters)",
     fix: "set SCR_ENABLE to 1 and reboot"}
  - {name: SCR_VM_I_COUNT, range: [10000, null], section: 5,
     why: "VM instructions per run: the script's runs stay below the default with a margin (tests/python/test_lua_script.py::test_instruction_budget_per_run)",
     fix: "set SCR_VM_I_COUNT to 10000 (default) or more"}
  - {name: SCR_HEAP_SIZE, range: [100000, null], section: 5, why: "the Lua heap the script needs once loaded and in flight, with room (measured, step 5)"}

  - {name: SERIAL1_PROTOCOL, equals: 2, section: 6, why: "MAVLink2 on the companion's UART: MAVLink 1 cannot carry signatures"}
  - {name: SERIAL1_BAUD, one_of: [921, 1500], section: 6, why: "340 kbit/s of signed commands at 500 Hz plus the telemetry",
     fix: "set SERIAL1_BAUD to 921 (921 600) or 1500 (1.5 Mbaud)"}
  - {name: BRD_SER1_RTSCTS, equals: 0, section: 6, why: "no flow control wired"}
  - {name: DPC_CHAN, equals: 1, section: 6, why: "the script accepts commands on SERIAL1's MAVLink channel only"}

  - {name: SYSID_THISMAV, equals: 1, section: 8, why: "the companion addresses system 1"}
  - {name: DPC_SYSID, equals: 42, section: 8, why: "the companion's system id: any other sender is refused"}
  - {name: DPC_COMPID, equals: 191, section: 8, why: "the companion's component (MAV_COMP_ID_ONBOARD_COMPUTER)"}
  - {name: FS_CRASH_CHECK, equals: 0, section: 8,
     why: "Copter's crash check compares its own (unused) attitude targets and could disarm a healthy vehicle"}
  - {name: SCHED_LOOP_RATE, equals: 400, section: 8, why: "overrides reach the ESCs once per main loop; above 400 is experimental"}
  - {name: "RC{n}_OPTION", n: [1, 16], equals: 31, section: 8, why: "an RC switch as Motor Emergency Stop, which the script obeys",
     fix: "set RCx_OPTION of a free switch channel to 31 (Motor Emergency Stop)"}

  - {name: DPC_ENABLE, equals: 1, section: 9, why: "0 stops the script from acting"}
  - {name: DPC_TIMEOUT_MS, range: [20, 100], section: 9,
     why: "override lifetime and silence before the failsafe: shorter trips on a few lost commands, longer flies a stalled companion blind",
     fix: "set DPC_TIMEOUT_MS to 50 (default)"}
  - {name: DPC_FS_ACT, one_of: [0, 1], section: 9, why: "0 = LAND, 1 = cut"}
  - {name: DPC_ACK, range: [1, 10], section: 9, why: "one acknowledgement per N commands (5 at 921 600 baud)"}
  - {name: DPC_MODE, equals: 20, section: 9, why: "commands drive the motors in GUIDED_NOGPS only"}
  - {name: DPC_BENCH, equals: 0, section: 9, why: "bench only: lets unsigned frames or USB through. Never fly with it set"}
  - {name: DPC_BOOT, range: [1, null], section: 9,
     why: "the script's boot counter: at least 1 once the script has started (missing: the script is not running)",
     fix: "copy dapcf_rotor.lua to APM/scripts, set SCR_ENABLE 1 and reboot; never reset DPC_BOOT"}

not_checked:
  - {name: BATT_VOLT_MULT, why: "board calibration against a meter"}
  - {name: BATT_AMP_PERVLT, why: "board calibration against a meter"}
  - {name: RCMAP_THROTTLE, why: "only used when MOT_PWM_MIN/MAX are 0, which the check refuses"}
  - {name: DPC_SIGN_TS, why: "kept by the script"}
  - {name: FS_THR_ENABLE, why: "Copter's own failsafes, as for any flight"}
  - {name: FS_GCS_ENABLE, why: "Copter's own failsafes, as for any flight"}
