<?xml version="1.0" encoding="UTF-8"?>
<additional xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/additional_file.xsd">
    <!-- 150 kW depot charger, Fontvieille -->
    <chargingStation id="cs_depot" lane="1908#0_1" startPos="15.00" endPos="101.10" power="150000" efficiency="0.95" name="depot charger (Fontvieille)"/>
</additional>
