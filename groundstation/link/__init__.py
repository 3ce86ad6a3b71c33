"""The ground station's MAVLink side: the vehicle client (``client``), scenarios flown over
MAVLink (``fly``, ``refly``), tlogs (``tlog``), the live view (``watch``), and the same client
against a vehicle in this process (``simulated_vehicle``)."""
