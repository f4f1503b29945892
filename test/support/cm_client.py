"""A controller_manager client for tests, run in the ros2_control tree's environment (its controller_manager_msgs
are not importable in the test process): one JSON request per line on stdin, one JSON answer per line on stdout.

    {"call": "list"}                                        -> {"ok": true, "states": {"arm_controller": "active"}}
    {"call": "switch", "activate": [...], "deactivate": [...]} -> {"ok": true}

It stays up between requests, so a test pays for start-up and discovery once.
"""
import json
import sys

import rclpy
from controller_manager_msgs.srv import ListControllers, SwitchController
from rclpy.executors import SingleThreadedExecutor


def main():
    manager = sys.argv[1] if len(sys.argv) > 1 else "/controller_manager"
    rclpy.init()
    node = rclpy.create_node("cm_test_client")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    clients = {"list": node.create_client(ListControllers, f"{manager}/list_controllers"),
               "switch": node.create_client(SwitchController, f"{manager}/switch_controller")}

    def call(client, request):
        if not client.wait_for_service(timeout_sec=30.0):
            return None
        future = client.call_async(request)
        executor.spin_until_future_complete(future, timeout_sec=30.0)
        return future.result()

    print(json.dumps({"ok": True, "ready": True}), flush=True)
    for line in sys.stdin:
        req = json.loads(line)
        if req["call"] == "list":
            res = call(clients["list"], ListControllers.Request())
            answer = {"ok": res is not None,
                      "states": {c.name: c.state for c in res.controller} if res is not None else {}}
        else:
            res = call(clients["switch"], SwitchController.Request(
                activate_controllers=req.get("activate", []), deactivate_controllers=req.get("deactivate", []),
                strictness=SwitchController.Request.STRICT))
            answer = {"ok": bool(res is not None and res.ok)}
        print(json.dumps(answer), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
